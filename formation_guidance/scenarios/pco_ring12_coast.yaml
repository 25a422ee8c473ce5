# Twelve deputies on a 1 km projected circular orbit (PCO) around a CanX-4&5-like chief,
# 30 deg apart (phase_deg is a0 of Sengupta 2003 Eq. 3.12), coasting (method none): a load
# test for the sim with N deputies, each with its own thruster. Odd deputies carry a mass
# model (6 kg, Isp 70 s: cold gas like CanX-4&5's CNAPS); deputies 1 and 2 publish their
# states with navigation error (the truth stays on /<name>/state_truth). The initial states
# are HCW PCO states, not rate-matched: with e = 0.025 and J2-J6 the ring deforms (ranges
# 0.73 ... 1.53 km after one orbit in `formation demo --scenario pco_ring12_coast`).
name: pco_ring12_coast
chief: {perigee_alt_m: 550000, e: 0.025, i_deg: 97.6, raan_deg: 99.56, argp_deg: 0, M_deg: 0}
navigation_seed: 7
deputies:
  - name: sat01
    initial: {type: pco, radius_m: 1000, phase_deg: 0}
    thruster: {accel_max_mps2: 0.0008475, mass_kg: 6.0, isp_s: 70.0}
    navigation: {pos_sigma_m: 5.0, vel_sigma_mps: 0.005}
  - name: sat02
    initial: {type: pco, radius_m: 1000, phase_deg: 30}
    thruster: {accel_max_mps2: 0.0005}
    navigation: {pos_sigma_m: 5.0, vel_sigma_mps: 0.005}
  - name: sat03
    initial: {type: pco, radius_m: 1000, phase_deg: 60}
    thruster: {accel_max_mps2: 0.001, mass_kg: 6.0, isp_s: 70.0}
  - name: sat04
    initial: {type: pco, radius_m: 1000, phase_deg: 90}
    thruster: {accel_max_mps2: 0.0008475}
  - name: sat05
    initial: {type: pco, radius_m: 1000, phase_deg: 120}
    thruster: {accel_max_mps2: 0.0005, mass_kg: 6.0, isp_s: 70.0}
  - name: sat06
    initial: {type: pco, radius_m: 1000, phase_deg: 150}
    thruster: {accel_max_mps2: 0.001}
  - name: sat07
    initial: {type: pco, radius_m: 1000, phase_deg: 180}
    thruster: {accel_max_mps2: 0.0008475, mass_kg: 6.0, isp_s: 70.0}
  - name: sat08
    initial: {type: pco, radius_m: 1000, phase_deg: 210}
    thruster: {accel_max_mps2: 0.0005}
  - name: sat09
    initial: {type: pco, radius_m: 1000, phase_deg: 240}
    thruster: {accel_max_mps2: 0.001, mass_kg: 6.0, isp_s: 70.0}
  - name: sat10
    initial: {type: pco, radius_m: 1000, phase_deg: 270}
    thruster: {accel_max_mps2: 0.0008475}
  - name: sat11
    initial: {type: pco, radius_m: 1000, phase_deg: 300}
    thruster: {accel_max_mps2: 0.0005, mass_kg: 6.0, isp_s: 70.0}
  - name: sat12
    initial: {type: pco, radius_m: 1000, phase_deg: 330}
    thruster: {accel_max_mps2: 0.001}
maneuver: {method: none, periods: 1}
gravity: {zonals: [2, 3, 4, 5, 6]}
