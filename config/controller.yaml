# heeltoe_controller parameters (thesis ch. 5) used by walk.py / make walk.
heeltoe_controller:
  ros__parameters:
    use_sim_time: true
    rate_hz: 200.0
    preview_time: 1.6         # [s]
    zmp_weight: 1.0
    jerk_weight: 1.0e-6
    # Closed on the measured (ankle force-torque) ZMP, the contract's default.  In PyBullet the
    # heel/toe edge contacts make that ZMP jump by decimetres for a few ticks, so its
    # disagreement with the model is low-passed and only partly fed to the integral
    # (walk measurements: README "Status").
    zmp_feedback: true
    zmp_filter_time: 0.05     # [s] low-pass of the measured-vs-model ZMP error
    zmp_feedback_gain: 0.3    # share of that error fed to the integral
    plan_zmp_model: whole_body  # the plan's own ZMP: multi-body (URDF), not the thesis' three masses
    # beyond the thesis (README "Status"): foot force difference control in double support and
    # against early touchdowns, swing foot placed through the measured trunk pose
    force_control_gain: 4.0e-5  # [m/(N s)] (sweep 2e-5..5e-5 on 4 gaits: 4e-5 best, README "Status")
    force_control_time: 1.0     # [s] leak of the relative foot height
    force_control_limit: 0.01   # [m]
    swing_foot_feedback: true
    swing_fade_time: 0.4        # [s] (smoothstep fade after touchdown; 0.1 s: 27.4 mm x, 0.2-0.6 s: 21 mm)
    # push recovery (issue #15, on with step_adjustment): a foot that lands under a trunk tilted by a
    # push has its rotation faded at most this fast (10 deg/s; the un-pushed walk lands within 0.8 deg)
    swing_fade_max_rate: 0.1745 # [rad/s]
    zmp_edge_margin: 0.02       # [m] single support: aim the ZMP 2 cm inside the stance heel/toe edges
    touchdown_adaptation: true  # a heel loaded before its planned touchdown lands the rest higher
    # push recovery by stepping (issue #15): ask the planner to move the next footstep when the
    # capture point leaves what the plan absorbs (never fires on the un-pushed walk)
    step_adjustment: true
    step_adjustment_max: 0.2    # [m] largest footstep move per axis
    ankle_damping: 1000.0       # [N m s/rad] ankle damping control of each loaded foot's pitch (0: off)
    ankle_roll_damping: 500.0   # [N m s/rad] ... and roll (300 is near its stability limit: 200 oscillates)
    ankle_damping_time: 1.0     # [s] their leak
    approach_time: 1.0          # [s] IDLE: smooth move from the measured pose to the plan's first sample
    autostart: false
    sensor_timeout: 0.05      # [s] sim time
    # no ground truth in the loop (issue #16): IMU + contact-aided leg odometry
    # (heeltoe_controller.estimator); `odom` (the sim's ground truth) stays an option
    trunk_state_source: estimator
    contact_force_threshold: 20.0  # [N]
