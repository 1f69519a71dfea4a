# heeltoe robot model: the one source of truth for planner, controller and simulator.
# Thesis table 6.1 (simplified Reem-C biped) plus what a simulator needs.
# SI units. Frames follow REP-103 (x forward, y left, z up); the thesis' y points right.
name: heeltoe_reemc_biped

# --- thesis table 6.1 ---------------------------------------------------------------
thigh_length: 0.35        # l_t [m]  hip pitch axis -> knee axis
shank_length: 0.35        # l_s [m]  knee axis -> ankle axis
foot_length: 0.224        # l_f [m]  heel edge -> toe edge
foot_width: 0.147         # u   [m]
heel_to_ankle_ratio: 0.5  # eta [-]  (heel -> ankle) / l_f
leg_mass: 16.0            # m_leg [kg] everything below the hip, per leg
total_mass: 80.0          # M [kg]

# --- geometry the thesis leaves open -------------------------------------------------
hip_width: 0.23           # [m] distance between the hip joints (= stand-pose step width)
ankle_height: 0.0         # [m] ankle axis above the sole plane (thesis model: 0, ankle on the sole)
foot_thickness: 0.03      # [m] foot box height, the box sits above the sole plane
trunk_size: [0.20, 0.32, 0.40]   # [m] trunk box (visual / collision), centred on its COM
trunk_com_offset: [0.0, 0.0, 0.0] # [m] trunk COM relative to base_link (hip centre line)

# --- per-leg mass distribution (sums to leg_mass) -------------------------------------
link_masses:              # [kg]
  hip_yaw: 0.5
  hip_roll: 0.5
  thigh: 6.5
  shank: 5.0
  ankle_pitch: 0.5
  foot: 3.0

# --- joints: [lower, upper] [rad], velocity [rad/s], effort [N m] -----------------------
# Pitch is positive about +y (REP-103): a negative hip pitch swings the leg forward,
# a positive knee angle bends the knee, a negative ankle pitch lifts the toe.
joint_limits:
  hip_yaw:     {lower: -0.6, upper: 0.6, velocity: 8.0, effort: 200.0}
  hip_roll:    {lower: -0.6, upper: 0.6, velocity: 8.0, effort: 300.0}
  hip_pitch:   {lower: -2.0, upper: 1.2, velocity: 10.0, effort: 350.0}
  knee:        {lower: -0.05, upper: 2.6, velocity: 10.0, effort: 400.0}
  ankle_pitch: {lower: -1.2, upper: 1.2, velocity: 10.0, effort: 300.0}
  ankle_roll:  {lower: -0.6, upper: 0.6, velocity: 8.0, effort: 200.0}
joint_damping: 0.1        # [N m s/rad] viscous damping in the URDF
joint_friction: 0.0       # [N m]

# --- contact ---------------------------------------------------------------------------
foot_lateral_friction: 1.0
foot_rolling_friction: 0.0
foot_spinning_friction: 0.01

# --- sensors ---------------------------------------------------------------------------
# Six-axis force-torque sensors sit at the ankle frames (l_ankle / r_ankle); the IMU at base_link.
ft_sensor_frames: [l_ankle, r_ankle]
imu_frame: base_link
