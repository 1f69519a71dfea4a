# heeltoe_sim parameters.
heeltoe_sim:
  ros__parameters:
    physics_rate_hz: 1000.0
    control_rate_hz: 200.0    # must equal heeltoe_controller rate_hz (walk.py keeps them equal)
    lockstep: true
    real_time_factor: 1.0
    gui: false
    push_duration: 0.1        # [s]
    stand_height: 0.55        # [m] = the planner's trunk_height (walk.py keeps them equal)
    # the nominal sensor noise (issue #16; levels: README "Sensor models, model mismatch, engines");
    # the node's own default is ideal sensors (custom, all levels 0)
    sensor_profile: nominal
