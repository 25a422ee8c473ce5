# Two deputies on a 200 m projected circular orbit (PCO) around a CanX-4&5-like chief, on
# opposite sides (phase_deg, a0 of Sengupta 2003 Eq. 3.12, 0 and 180 deg), each to a 400 m PCO
# at its own phase in one orbit at 1e-3 m/s^2 (issue 10's two-deputy case). `formation plan`
# plans both, flies them together and reports the minimum separation of every pair against
# maneuver.keep_out_m.
name: two_deputies_pco200_pco400
description: two deputies from 200 m to 400 m PCOs (phases 0, 180 deg) in one orbit
chief: {perigee_alt_m: 550000, e: 0.025, i_deg: 97.6, raan_deg: 99.56, argp_deg: 0, M_deg: 0}
deputies:
  - name: deputy1
    initial: {type: pco, radius_m: 200, phase_deg: 0}
    target: {type: pco, radius_m: 400, phase_deg: 0}
    thruster: {accel_max_mps2: 0.001}
  - name: deputy2
    initial: {type: pco, radius_m: 200, phase_deg: 180}
    target: {type: pco, radius_m: 400, phase_deg: 180}
    thruster: {accel_max_mps2: 0.001}
maneuver: {method: stm_corrected, periods: 1, pos_tol_m: 2.5, vel_tol_mps: 0.1}
gravity: {zonals: [2, 3, 4, 5, 6]}
