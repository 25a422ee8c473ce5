# CanX-4&5 50 m PCO -> 100 m PCO in half an orbit (Eyer & Damaren 2009, Tables 2 and 4).
# PCO in the projected-circle form of Sengupta 2003 Eq. 3.12; phase_deg is a0 at t = 0.
name: canx45_pco50_pco100
description: CanX-4&5 deputy from a 50 m to a 100 m projected circular orbit in half an orbit
chief: {perigee_alt_m: 550000, e: 0.025, i_deg: 97.6, raan_deg: 99.56, argp_deg: 0, M_deg: 0}
deputies:
  - name: deputy1
    initial: {type: pco, radius_m: 50, phase_deg: 180}
    target: {type: pco, radius_m: 100, phase_deg: 180}
    thruster: {accel_max_mps2: 0.0008475}
maneuver: {method: stm_corrected, periods: 0.5, pos_tol_m: 2.5, vel_tol_mps: 0.1}
gravity: {zonals: [2, 3, 4, 5, 6]}
