# Sengupta 2003 Sec. 5.4.3, Table 5.4 case 2: high-eccentricity chief, PCO 10 km (alpha0 0) -> 20 km (alpha0 90),
# Lyapunov continuous control (Eqs 5.17) with the Table 5.4 gains; gravity J2-J6.
name: sengupta_highe_pco10000_pco20000_a90_j2j6
description: Lyapunov reconfiguration, high-e chief, PCO 10 km -> 20 km, alpha0 0 -> 90 deg (J2-J6)
chief: {a_m: 42095700, e: 0.8182, i_deg: 50, raan_deg: 0, argp_deg: 0, M_deg: 180}
deputies:
  - name: deputy1
    initial: {type: pco_elements, radius_m: 10000, phase_deg: 0}
    target: {type: pco_elements, radius_m: 20000, phase_deg: 90}
    thruster: {accel_max_mps2: 1.0}   # the thesis's control is unsaturated
maneuver:
  method: lyapunov
  periods: 3
  control_period_s: 60
  desired: truth
  desired_at_orbits: 3
  gains: {c1_sqrt_c2: 2.0, c2_n2: 5.0, c3_sqrt_2c4: 1.0, c4_n2: 2.0, c5_n: 4.0}
gravity: {zonals: [2, 3, 4, 5, 6]}
