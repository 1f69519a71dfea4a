# heeltoe_controller parameters (thesis ch. 5) used by walk.py / make walk.
heeltoe_controller:
  ros__parameters:
    use_sim_time: true
    rate_hz: 200.0
    preview_time: 1.6         # [s]
    zmp_weight: 1.0
    jerk_weight: 1.0e-6
    # The node's default is zmp_feedback: true (the contract).  In PyBullet the heel-strike
    # impacts of the 0.1 s double support make the ankle-wrench ZMP jump by decimetres, and
    # integrating that error destabilises the walk (measured: falls 0.7 s in); the preview
    # controller on the three-mass model (feed-forward + model integral) walks all 12 steps.
    # walk.py's comparison walk runs zmp_feedback:=true (see README "Status").
    zmp_feedback: false
    zmp_filter_time: 0.05     # [s] low-pass of the measured-vs-model ZMP error (when feedback is on)
    zmp_feedback_gain: 0.3    # share of that error fed to the integral (0.3 walked in one process)
    autostart: false
    sensor_timeout: 0.05      # [s] sim time
    contact_force_threshold: 20.0  # [N]
