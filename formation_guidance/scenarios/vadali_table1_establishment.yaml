# Vadali, Schaub & Alfriend 1999, "Fuel-Optimal Multi-Impulse Control", Table 1: the deputy
# starts 100 m low in a, 0.05 deg high in i and 0.01 deg low in RAAN from its rate-matched
# place (di = 0.006 deg, da = -1.93 m, de = 0.000572); up to six impulses in mean elements.
# The paper's chief elements are mean elements; here they are the chief's osculating ones
# (the planner works from the Brouwer mean elements of the states it is given). The plan's
# burns are corrected against the J2 model (beyond the paper) to meet the 10 m tolerance.
name: vadali_table1_establishment
description: Vadali 1999 Table 1, multi-impulse formation establishment in mean elements
chief: {a_m: 7555000, e: 0.05, i_deg: 48, raan_deg: 0, argp_deg: 10, M_deg: 120}
deputies:
  - name: deputy1
    initial: {type: elements_delta, da_m: -101.93, de: 0.000572, di_deg: 0.056, draan_deg: -0.01}
    target: {type: elements_delta, da_m: -1.93, de: 0.000572, di_deg: 0.006}
    thruster: {accel_max_mps2: 0.02}
maneuver:
  method: vadali_multi_impulse
  periods: 2
  pos_tol_m: 10
  vel_tol_mps: 0.01
  starts: 2
gravity: {zonals: [2]}
