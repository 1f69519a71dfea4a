# heeltoe_planner parameters: thesis table 7.1 (the walk it plans).
heeltoe_planner:
  ros__parameters:
    use_sim_time: true
    n_steps: 12
    step_length: 0.6          # l_step [m]
    step_time: 1.0            # t_s [s]
    double_support_ratio: 0.1 # DSR = t_ds / t_s
    start_time: 0.7           # [s]
    end_time: 0.8             # [s]
    trunk_height: 0.55        # h [m]
    step_width: 0.23          # w [m]
    sample_time: 0.005        # [s]
    heel_toe: true            # false: flat-foot baseline
    ik_method: analytic       # analytic | numerical | sampling
