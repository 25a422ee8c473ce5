# Lim & Bang 2008 Case I (Sec. 4.1, Table 2): three satellites, two on a 400 m projected
# circular orbit (PCO) at phases 45 and 225 deg and one at the origin of the LVLH frame, to
# an equilateral triangle on a 1 km PCO inclined at +26.56 deg in half an orbit (tau_f = pi)
# of a 550 km circular reference orbit (the chief: the paper's LVLH origin, a reference orbit
# and not an obstacle), 17 nodes, keep-out 50 m between deputies, |u| <= 0.003 m/s^2.
# The paper gives no inclination of the reference orbit: 97.6 deg (sun-synchronous-like).
name: lim_bang_case1_triangle
description: Lim & Bang Case I, 3 deputies (400 m PCO + origin) to a 1 km PCO triangle
chief: {perigee_alt_m: 550000, e: 0.0, i_deg: 97.6, raan_deg: 0, argp_deg: 0, M_deg: 0}
deputies:
  - name: sv1
    initial: {type: pco, radius_m: 400, phase_deg: 45}
    thruster: {accel_max_mps2: 0.003}
  - name: sv2
    initial: {type: lvlh, r_m: [0, 0, 0], v_mps: [0, 0, 0]}
    thruster: {accel_max_mps2: 0.003}
  - name: sv3
    initial: {type: pco, radius_m: 400, phase_deg: 225}
    thruster: {accel_max_mps2: 0.003}
maneuver:
  method: collocation
  periods: 0.5
  collocation_nodes: 17
  keep_out_m: 50
  fuel_weight: 0.0
  pos_tol_m: 50
  vel_tol_mps: 0.05
formation_target: {type: pco_polygon, radius_m: 1000, inclination_deg: 26.56}
gravity: {zonals: [2, 3, 4, 5, 6]}
