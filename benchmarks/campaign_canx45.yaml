# The campaign file of docs/campaign.md (issue 14 item 1): CanX-4&5 1000 m ATO -> 500 m ATO,
# stm_corrected, 10,000 samples of burn timing, thrust magnitude and pointing errors.
#   .venv/bin/formation campaign run benchmarks/campaign_canx45.yaml -o out/canx45.parquet
#   .venv/bin/formation campaign report out/canx45.parquet
campaign:
  scenario: canx45_ato1000_ato500
  method: stm_corrected
  samples: 10000
  seed: 7
  dispersions:
    burn_start_s: 2.0
    thrust_magnitude_frac: 0.01
    pointing_deg: 0.1
    nav_pos_m: 0.5
    nav_vel_mps: 0.0005
    chief_a_m: 0.0
    formation_scale_frac: 0.0
  replan: false
