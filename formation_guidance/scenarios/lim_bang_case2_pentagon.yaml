# Lim & Bang 2008 Case II (Sec. 4.2, Table 3): five satellites evenly spaced on a 2 km PCO
# (phases 0, 72, ..., 288 deg) re-sized to a regular pentagon on a 1 km PCO inclined at
# +26.56 deg in half an orbit of a 550 km circular reference orbit; 17 nodes, keep-out 50 m,
# |u| <= 0.003 m/s^2; five satellites use the inequality form of the final configuration
# (Eqs 16, 22).
name: lim_bang_case2_pentagon
description: Lim & Bang Case II, 5 deputies from a 2 km PCO to a 1 km PCO pentagon
chief: {perigee_alt_m: 550000, e: 0.0, i_deg: 97.6, raan_deg: 0, argp_deg: 0, M_deg: 0}
deputies:
  - {name: sv1, initial: {type: pco, radius_m: 2000, phase_deg: 0}, thruster: {accel_max_mps2: 0.003}}
  - {name: sv2, initial: {type: pco, radius_m: 2000, phase_deg: 72}, thruster: {accel_max_mps2: 0.003}}
  - {name: sv3, initial: {type: pco, radius_m: 2000, phase_deg: 144}, thruster: {accel_max_mps2: 0.003}}
  - {name: sv4, initial: {type: pco, radius_m: 2000, phase_deg: 216}, thruster: {accel_max_mps2: 0.003}}
  - {name: sv5, initial: {type: pco, radius_m: 2000, phase_deg: 288}, thruster: {accel_max_mps2: 0.003}}
maneuver:
  method: collocation
  periods: 0.5
  collocation_nodes: 17
  keep_out_m: 50
  pos_tol_m: 50
  vel_tol_mps: 0.05
formation_target: {type: pco_polygon, radius_m: 1000, inclination_deg: 26.56}
gravity: {zonals: [2, 3, 4, 5, 6]}
