# Lim & Bang 2008 Case III (Sec. 4.3, Table 4): four satellites configured into a square on
# a 1 km PCO inclined at +26.56 deg in half an orbit of a 550 km circular reference orbit;
# 17 nodes, keep-out 50 m, |u| <= 0.003 m/s^2. The paper does not give the initial states;
# these are ours: four satellites just released from a launcher at the origin, strung along
# track 100 m apart with separation velocities of a few cm/s (radial, along-track and
# cross-track), as after a dispenser's sequential release.
name: lim_bang_case3_square
description: Lim & Bang Case III, 4 released deputies (our initial states) to a 1 km PCO square
chief: {perigee_alt_m: 550000, e: 0.0, i_deg: 97.6, raan_deg: 0, argp_deg: 0, M_deg: 0}
deputies:
  - name: sv1
    initial: {type: lvlh, r_m: [0, -150, 0], v_mps: [0.0, -0.05, 0.02]}
    thruster: {accel_max_mps2: 0.003}
  - name: sv2
    initial: {type: lvlh, r_m: [0, -50, 0], v_mps: [0.03, 0.0, -0.02]}
    thruster: {accel_max_mps2: 0.003}
  - name: sv3
    initial: {type: lvlh, r_m: [0, 50, 0], v_mps: [-0.03, 0.0, 0.02]}
    thruster: {accel_max_mps2: 0.003}
  - name: sv4
    initial: {type: lvlh, r_m: [0, 150, 0], v_mps: [0.0, 0.05, -0.02]}
    thruster: {accel_max_mps2: 0.003}
maneuver:
  method: collocation
  periods: 0.5
  collocation_nodes: 17
  keep_out_m: 50
  pos_tol_m: 50
  vel_tol_mps: 0.05
formation_target: {type: pco_polygon, radius_m: 1000, inclination_deg: 26.56}
gravity: {zonals: [2, 3, 4, 5, 6]}
