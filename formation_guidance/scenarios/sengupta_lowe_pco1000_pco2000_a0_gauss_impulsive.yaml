# Sengupta 2003 Sec. 5.4.1, Table 5.1 row alpha0_f = 0 deg: low-eccentricity chief, PCO 1 km (alpha0 0)
# -> 2 km (alpha0 0), the optimal two impulses in mean elements (Sec. 5.2) flown as finite burns; J2-J6.
# Tolerances: 1% of the final radius (the issue's target for the re-flown relative orbit).
name: sengupta_lowe_pco1000_pco2000_a0_gauss_impulsive
description: optimal two-impulse reconfiguration in mean elements, low-e chief, PCO 1 km -> 2 km, alpha0 0 -> 0 deg (J2-J6)
chief: {a_m: 7100000, e: 0.005, i_deg: 70, raan_deg: 0, argp_deg: 0, M_deg: 0}
deputies:
  - name: deputy1
    initial: {type: pco_elements, radius_m: 1000, phase_deg: 0}
    target: {type: pco_elements, radius_m: 2000, phase_deg: 0}
    thruster: {accel_max_mps2: 0.01}
maneuver:
  method: gauss_impulsive
  periods: 1
  pos_tol_m: 20
  vel_tol_mps: 0.05
gravity: {zonals: [2, 3, 4, 5, 6]}
