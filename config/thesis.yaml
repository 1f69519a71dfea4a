# walk.py --profile thesis: the thesis' own model end to end (issue #17), every aid beyond the
# thesis off.  Loaded on top of planner.yaml / controller.yaml (explicit --param still wins); the
# report's "thesis_pure" comparison walk uses it too.  README "Status" says how it walks.
heeltoe_planner:
  ros__parameters:
    whole_body_iterations: 0   # the three-mass trunk of eq. (4.3)-(4.7) as it is (no whole-body correction)
    lateral_omega: 3.141592653589793  # ω3 = π / t_s (t_s = 1 s, table 7.1): the thesis' lateral ZMP, eq. (3.19), with the appendix-A correction
    rest_correction: false     # the trunk BVP with the thesis' plain boundary values (no start/end rest correction)
heeltoe_controller:
  ros__parameters:
    plan_zmp_model: three_mass # eq. (2.3): the plan's own ZMP is its three-mass ZMP (its trunk is the three-mass one)
    output_row: thesis         # D of eq. (5.10) as the thesis writes it (the feet moving with the trunk)
    riccati: eigen             # P by the eigenvector method, eq. (5.19)-(5.20) (the unstable eigenvectors of O)
    zmp_feedback: true         # closed on the measured (ankle F/T) ZMP, eq. (6.1)
    zmp_filter_time: 0.0       # no low-pass of the measured ZMP
    zmp_feedback_gain: 1.0     # the whole measured error
    force_control_gain: 0.0    # no foot force difference control
    swing_foot_feedback: false # the swing foot through the planned trunk pose
    zmp_edge_margin: 0.0       # the reference ZMP as planned
    touchdown_adaptation: false
    ankle_damping: 0.0         # no ankle damping control
    ankle_roll_damping: 0.0
