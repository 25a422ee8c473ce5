# formation-guidance configured from ROS parameters alone: no scenario file, so the node
# knows its task (deputy, target, window, thruster, gravity model, tolerances) but no true
# initial state; it plans from the states it receives on /chief/state and /deputy1/state.
# The task is CanX-4&5's 1000 m -> 500 m along-track manoeuvre (Eyer & Damaren 2009,
# Tables 2 and 4); fly it against the sim with
#   formation-sim --ros-args --params-file config/sim_canx45_ato1000_ato500.params.yaml
#   formation-guidance --ros-args --params-file config/guidance_canx45_ato500.params.yaml
# Every parameter is listed in docs/parameters.md.
formation_guidance:
  ros__parameters:
    deputy: deputy1
    chief: chief
    method: stm_corrected          # stm | stm_corrected | lyapunov | mean_oe_feedback
    target_type: ato               # ato {target_separation_m} | pco, pco_elements {target_radius_m, target_phase_deg}
    target_separation_m: 500.0
    pos_tol_m: 2.5                 # per LVLH component at t_f
    vel_tol_mps: 0.1
    accel_max_mps2: 0.0008475
    gravity_zonals: [2, 3, 4, 5, 6]  # degrees; [0]: point mass. gravity_mu, gravity_re_m: Earth's
    periods: 1.0                   # chief orbits from the plan epoch; or duration_s (s)
    # t1_s: 0.0                    # fixed impulse times (s), both or neither; else optimised
    # t2_s: 2900.0
    # How the node runs (not the task):
    autostart: true                # plan on the first usable states (false: wait for a start request)
    stale_after_s: 60.0            # sim s after which a state is stale
    state_deadline_s: 2.0          # wall s without a state: hold, status ERROR; 0: off (>= 0.5)
    state_lease_s: 1.0             # liveliness lease of the state publishers (>= 1.0); 0: off
    managed: false                 # true: wait unconfigured for lifecycle transitions
    executor: single               # single | multi | events
