# heeltoe_controller parameters (thesis ch. 5).
heeltoe_controller:
  ros__parameters:
    use_sim_time: true
    rate_hz: 200.0
    preview_time: 1.6         # [s]
    zmp_weight: 1.0
    jerk_weight: 1.0e-6
    zmp_feedback: true
    autostart: false
    sensor_timeout: 0.05      # [s] sim time
    contact_force_threshold: 20.0  # [N]
