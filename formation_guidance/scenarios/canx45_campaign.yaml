# The CanX-4&5 formation campaign as one flight (Eyer & Damaren 2009, Section 1; issue 16
# item 7): 1000 m ATO for 50 orbits, to 500 m ATO, 50 orbits, to 50 m PCO, 50 orbits, to
# 100 m PCO, 50 orbits. Each reconfiguration is the built-in scenario of that name (its
# target, method, window and tolerances); three reconfigurations join the four formations.
name: canx45_campaign
description: CanX-4&5 campaign, ATO 1000 m -> ATO 500 m -> PCO 50 m -> PCO 100 m, 50 orbits each
chief: {perigee_alt_m: 550000, e: 0.025, i_deg: 97.6, raan_deg: 99.56, argp_deg: 0, M_deg: 0}
deputies:
  - name: deputy1
    initial: {type: ato, separation_m: 1000}
    thruster: {accel_max_mps2: 0.0008475}
mission:
  phases:
    - {scenario: canx45_ato1000_ato500, coast_periods: 50}
    - {scenario: canx45_ato500_pco50, coast_periods: 50}
    - {scenario: canx45_pco50_pco100, coast_periods: 50}
  final_coast_periods: 50
gravity: {zonals: [2, 3, 4, 5, 6]}
