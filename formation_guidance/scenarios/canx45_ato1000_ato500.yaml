# CanX-4&5 1000 m ATO -> 500 m ATO in one orbit (Eyer & Damaren 2009, Tables 2 and 4).
# Without maneuver.t1_s / t2_s the stm and stm_corrected methods choose the impulse times.
name: canx45_ato1000_ato500
description: CanX-4&5 deputy from a 1000 m to a 500 m along-track orbit, STM-optimised two-impulse
chief: {perigee_alt_m: 550000, e: 0.025, i_deg: 97.6, raan_deg: 99.56, argp_deg: 0, M_deg: 0}
deputies:
  - name: deputy1
    initial: {type: ato, separation_m: 1000}
    target: {type: ato, separation_m: 500}
    thruster: {accel_max_mps2: 0.0008475}
maneuver: {method: stm_corrected, periods: 1, pos_tol_m: 2.5, vel_tol_mps: 0.1}
gravity: {zonals: [2, 3, 4, 5, 6]}
