# formation-guidance configured from ROS parameters alone: no scenario file, so the node
# knows its task (deputy, target, window, thruster, gravity model, tolerances) but no true
# initial state; it plans from the states it receives on /chief/state and /deputy1/state.
# The task is CanX-4&5's 1000 m -> 500 m along-track manoeuvre (Eyer & Damaren 2009,
# Tables 2 and 4); fly it against the sim with
#   formation-sim --ros-args -p scenario:=canx45_ato1000_ato500 -p hold_until_schedule:=true
#   formation-guidance --ros-args --params-file config/guidance_canx45_ato500.params.yaml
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
