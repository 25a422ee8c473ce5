# Sengupta 2003 Sec. 5.4.3, Table 5.4 case 1: low-eccentricity chief, PCO 1 km (alpha0 0) -> 2 km (alpha0 0),
# Lyapunov continuous control (Eqs 5.17) with the Table 5.4 gains; gravity J2-J6.
name: sengupta_lowe_pco1000_pco2000_a0_j2j6
description: Lyapunov reconfiguration, low-e chief, PCO 1 km -> 2 km, alpha0 0 -> 0 deg (J2-J6)
chief: {a_m: 7100000, e: 0.005, i_deg: 70, raan_deg: 0, argp_deg: 0, M_deg: 0}
deputies:
  - name: deputy1
    initial: {type: pco_elements, radius_m: 1000, phase_deg: 0}
    target: {type: pco_elements, radius_m: 2000, phase_deg: 0}
    thruster: {accel_max_mps2: 1.0}   # the thesis's control is unsaturated
maneuver:
  method: lyapunov
  periods: 3
  control_period_s: 10
  desired: truth
  desired_at_orbits: 3
  gains: {c1_sqrt_c2: 2.0, c2_n2: 0.85, c3_sqrt_2c4: 1.0, c4_n2: 2.3, c5_n: 2.0}
gravity: {zonals: [2, 3, 4, 5, 6]}
