# formation-sim flying CanX-4&5's 1000 m -> 500 m along-track manoeuvre (Eyer & Damaren
# 2009, Tables 2 and 4) for a guidance node configured by
# config/guidance_canx45_ato500.params.yaml:
#   formation-sim --ros-args --params-file config/sim_canx45_ato1000_ato500.params.yaml
#   formation-guidance --ros-args --params-file config/guidance_canx45_ato500.params.yaml
# Every parameter is listed in docs/parameters.md; times are sim s unless they say wall s.
formation_sim:
  ros__parameters:
    scenario: canx45_ato1000_ato500  # built-in name or a YAML path
    step_s: 10.0                     # sim s per step (states and /clock once per step)
    real_time_factor: 1000.0         # sim s per wall s; 0: as fast as possible
    t_end_s: -1.0                    # < 0: the scenario's end
    cmd_timeout_s: -1.0              # a held accel_cmd expires after this; < 0: 2 steps
    min_subscribers: 1               # hold at t0 until this many read /chief/state
    hold_until_schedule: true        # ... and until each guided deputy's burn schedule
    hold_until_command: false        # (continuous methods: their first accel_cmd)
    hold_timeout_s: 600.0            # wall s; then exit 3
    exit_at_end: true
    lockstep: false                  # true: step only when every lockstep id acked
    lockstep_nodes: [""]             # ack ids; [""]: formation_guidance/<deputy> per guided deputy
    lockstep_timeout_s: 30.0         # wall s for the acks of one step; then exit 5
    cmd_deadline_s: 0.0              # wall s without accel_cmd while running: zero it; 0: off
    cmd_lease_s: 0.0                 # liveliness lease of accel_cmd publishers (>= 1.0); 0: off
    managed: false                   # true: wait unconfigured for lifecycle transitions
    executor: single                 # single | events
