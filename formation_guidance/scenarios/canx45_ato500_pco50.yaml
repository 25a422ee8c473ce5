# CanX-4&5 500 m ATO -> 50 m PCO in one orbit (Eyer & Damaren 2009, Tables 2 and 4).
# PCO in the projected-circle form of Sengupta 2003 Eq. 3.12; phase_deg is a0 at t = 0.
name: canx45_ato500_pco50
description: CanX-4&5 deputy from a 500 m along-track orbit to a 50 m projected circular orbit
chief: {perigee_alt_m: 550000, e: 0.025, i_deg: 97.6, raan_deg: 99.56, argp_deg: 0, M_deg: 0}
deputies:
  - name: deputy1
    initial: {type: ato, separation_m: 500}
    target: {type: pco, radius_m: 50, phase_deg: 180}
    thruster: {accel_max_mps2: 0.0008475}
maneuver: {method: stm_corrected, periods: 1, pos_tol_m: 2.5, vel_tol_mps: 0.1}
gravity: {zonals: [2, 3, 4, 5, 6]}
