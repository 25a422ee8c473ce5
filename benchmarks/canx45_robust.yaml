# CanX-4&5 1000 m ATO -> 500 m ATO with maneuver.robust (docs/campaign.md "Robust impulse times"):
#   .venv/bin/python -m formation_guidance.cli plan benchmarks/canx45_robust.yaml
name: canx45_robust
chief: {perigee_alt_m: 550000, e: 0.025, i_deg: 97.6, raan_deg: 99.56, argp_deg: 0, M_deg: 0}
deputies:
  - name: deputy1
    initial: {type: ato, separation_m: 1000}
    target: {type: ato, separation_m: 500}
    thruster: {accel_max_mps2: 0.0008475}
maneuver: {method: stm, periods: 1, pos_tol_m: 2.5, vel_tol_mps: 0.1, robust: {burn_start_s: 2.0, thrust_magnitude_frac: 0.01, pointing_deg: 0.1, samples: 100}}
gravity: {zonals: [2, 3, 4, 5, 6]}
