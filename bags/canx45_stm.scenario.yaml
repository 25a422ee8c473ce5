# Scenario of the golden bag bags/canx45_stm/ (from built-in canx45_ato1000_ato500, with maneuver {'method': 'stm'}). Written by bags/make_golden.py.
name: canx45_stm
description: CanX-4&5 deputy from a 1000 m to a 500 m along-track orbit, STM-optimised
  two-impulse
chief:
  perigee_alt_m: 550000
  e: 0.025
  i_deg: 97.6
  raan_deg: 99.56
  argp_deg: 0
  M_deg: 0
deputies:
- name: deputy1
  initial:
    type: ato
    separation_m: 1000
  target:
    type: ato
    separation_m: 500
  thruster:
    accel_max_mps2: 0.0008475
maneuver:
  method: stm
  periods: 1
  pos_tol_m: 2.5
  vel_tol_mps: 0.1
  t1_s: 4.35
  t2_s: 4768.73
gravity:
  zonals:
  - 2
  - 3
  - 4
  - 5
  - 6
