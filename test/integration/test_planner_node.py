"""planner_node as a process: latched plan topics, remote parameter changes (as ``ros2 param set``)."""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from integration_support import TIMEOUT, planner_input, planner_values
from nav_msgs.msg import Path
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from heeltoe_msgs_py.contract import (
    JOINT_NAMES,
    NODE_PLANNER,
    TOPIC_DIAGNOSTICS,
    TOPIC_PLAN_COM,
    TOPIC_PLAN_FOOTSTEPS,
    TOPIC_PLAN_JOINT_TRAJECTORY,
    TOPIC_PLAN_ZMP,
)
from heeltoe_msgs_py.plan_id import parse_plan_id
from heeltoe_msgs_py.plan_messages import joint_trajectory_to_arrays, path_to_arrays

TOPICS = (
    (TOPIC_PLAN_JOINT_TRAJECTORY, JointTrajectory),
    (TOPIC_PLAN_ZMP, Path),
    (TOPIC_PLAN_COM, Path),
    (TOPIC_PLAN_FOOTSTEPS, MarkerArray),
)


@pytest.fixture
def planner(nodes, probe):  # type: ignore[no-untyped-def]
    """planner_node running with use_sim_time false; stopped by the ``nodes`` fixture's finalizer."""
    proc = nodes.start("planner_node", params={"use_sim_time": False, "n_steps": 4})
    for spec, _ in TOPICS:
        probe.wait_for_publishers(spec.name, timeout=TIMEOUT)
    return proc


def _collect(probe):  # type: ignore[no-untyped-def]
    return {spec.name: probe.collect(spec, typ) for spec, typ in TOPICS}


def _duration(msg: JointTrajectory) -> float:
    t, _, _ = joint_trajectory_to_arrays(msg)
    return float(t[-1])


def test_latched_plan_topics(planner, probe):  # type: ignore[no-untyped-def]
    """A late subscriber with the contract QoS receives all four plan topics, consistent with one plan."""
    cols = _collect(probe)
    msgs = {name: col.wait_for(1, TIMEOUT)[0] for name, col in cols.items()}
    traj = msgs[TOPIC_PLAN_JOINT_TRAJECTORY.name]
    t, q, dq = joint_trajectory_to_arrays(traj)
    assert list(traj.joint_names) == list(JOINT_NAMES) and dq is not None
    # the plan's identity (heeltoe_msgs_py.plan_id): the trunk model (whole_body_iterations > 0)
    # first, then the sequence number; a plan from rest has no splice time
    assert traj.header.frame_id.split(";")[0] == "whole_body"
    pid = parse_plan_id(traj.header.frame_id)
    assert pid.model == "whole_body" and pid.seq is not None and pid.seq >= 1 and pid.splice_time is None
    assert abs(t[-1] - (0.7 + 4 * 1.0 + 0.8)) < 1e-6 and abs(t[1] - t[0] - 0.005) < 1e-9
    tz, zmp, _ = path_to_arrays(msgs[TOPIC_PLAN_ZMP.name])
    tc, com, quat = path_to_arrays(msgs[TOPIC_PLAN_COM.name])
    assert msgs[TOPIC_PLAN_ZMP.name].header.frame_id == "odom"
    assert len(tz) == len(tc) == len(t) and abs(tz[-1] - t[-1]) < 1e-6
    assert abs(com[0, 2] - 0.55) < 1e-9 and abs(quat[0, 3] - 1.0) < 1e-12
    ns = {m.ns for m in msgs[TOPIC_PLAN_FOOTSTEPS.name].markers}
    assert {"footprints", "support_polygons", "zmp"} <= ns


def test_good_parameter_replans_and_bad_one_is_refused(planner, probe):  # type: ignore[no-untyped-def]
    """Setting n_steps remotely replans (all four topics again); an infeasible step_length is refused
    with a reason naming it, and the old plan stays latched."""
    cols = _collect(probe)
    for col in cols.values():
        col.wait_for(1, TIMEOUT)
    res = probe.set_parameters(NODE_PLANNER, {"n_steps": 6})
    assert res[0].successful, res[0].reason
    for col in cols.values():
        col.wait_for(2, TIMEOUT)
    new = cols[TOPIC_PLAN_JOINT_TRAJECTORY.name].messages[-1]
    assert abs(_duration(new) - (0.7 + 6 * 1.0 + 0.8)) < 1e-6

    res = probe.set_parameters(NODE_PLANNER, {"step_length": 1.2})
    assert not res[0].successful
    assert "step_length = 1.2" in res[0].reason and "eq. (4.1)" in res[0].reason
    assert probe.get_parameters(NODE_PLANNER, ["step_length"])["step_length"] == pytest.approx(0.6)
    # the old plan is still the latched one: a fresh subscriber gets the 6-step plan
    late = probe.collect(TOPIC_PLAN_JOINT_TRAJECTORY, JointTrajectory)
    assert abs(_duration(late.wait_for(1, TIMEOUT)[0]) - 6.5 - 1.0) < 1e-6
    assert planner.alive()


def test_thesis_trunk_model_is_published_and_named(planner, probe):  # type: ignore[no-untyped-def]
    """whole_body_iterations 0 + rest_correction false + lateral_omega π/t_s (config/thesis.yaml)
    replan with the thesis' three-mass trunk and the joint trajectory names it; a lateral_omega
    beyond π/t_ds is refused naming the limit; back to the defaults names whole_body again."""
    import math

    col = probe.collect(TOPIC_PLAN_JOINT_TRAJECTORY, JointTrajectory)
    col.wait_for(1, TIMEOUT)
    n0 = len(col.messages)
    res = probe.set_parameters(
        NODE_PLANNER, {"whole_body_iterations": 0, "rest_correction": False, "lateral_omega": math.pi}, atomic=True
    )
    assert res[0].successful, res[0].reason
    msg = col.wait_for(n0 + 1, TIMEOUT)[-1]
    pid = parse_plan_id(msg.header.frame_id)
    assert pid.model == "three_mass"
    bad = probe.set_parameters(NODE_PLANNER, {"lateral_omega": 40.0})
    assert not bad[0].successful and "lateral_omega = 40.0" in bad[0].reason and "π / t_ds" in bad[0].reason
    res = probe.set_parameters(
        NODE_PLANNER, {"whole_body_iterations": 3, "rest_correction": True, "lateral_omega": 0.0}, atomic=True
    )
    assert res[0].successful, res[0].reason
    # set atomically: one replan (set one after the other, each may replan: three_mass until
    # whole_body_iterations is set); either way, once the replans settle, the newest plan names
    # whole_body, with a newer sequence number
    import time

    deadline = time.monotonic() + TIMEOUT
    while True:
        newest = parse_plan_id(col.messages[-1].header.frame_id)
        if newest.model == "whole_body" and newest.seq is not None and pid.seq is not None and newest.seq > pid.seq:
            break
        assert time.monotonic() < deadline, [m.header.frame_id for m in col.messages]
        time.sleep(0.05)


def test_out_of_range_parameter_is_refused(planner, probe):  # type: ignore[no-untyped-def]
    """A value outside a descriptor's range (trunk_height 3 m) is refused and the node keeps running."""
    res = probe.set_parameters(NODE_PLANNER, {"trunk_height": 3.0})
    assert not res[0].successful
    assert planner.alive()


def test_diagnostics_report_the_plan(planner, probe):  # type: ignore[no-untyped-def]
    """/diagnostics carries the planner's status with the plan summary."""
    col = probe.collect(TOPIC_DIAGNOSTICS, DiagnosticArray)

    def ours(m: DiagnosticArray) -> bool:
        return any("heeltoe_planner" in s.name and s.message == "plan published" for s in m.status)

    msg = col.wait_for(1, TIMEOUT, predicate=ours)[0]
    keys = set(planner_values(msg))
    assert {"plans_published", "min_zmp_margin_mm", "whole_body_zmp_error_rms_mm", "theta_i_rad"} <= keys


def test_goal_pose_is_planned_and_bad_goals_are_refused(planner, probe):  # type: ignore[no-untyped-def]
    """A /goal_pose in odom is planned as a footstep walk from the stand pose ending there (trunk
    path heading and end); malformed goals are refused, counted in /diagnostics, the plan stays."""
    import math

    from geometry_msgs.msg import PoseStamped

    from heeltoe_msgs_py.contract import TOPIC_GOAL_POSE

    com, diag, pub = planner_input(probe, TOPIC_GOAL_POSE, PoseStamped)

    def goal(x: float, y: float, yaw: float, frame: str = "odom", qz: float | None = None, qw: float | None = None) -> None:
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.y = x, y
        msg.pose.orientation.z = math.sin(0.5 * yaw) if qz is None else qz
        msg.pose.orientation.w = math.cos(0.5 * yaw) if qw is None else qw
        pub.publish(msg)

    goal(0.6, 0.3, 0.5)
    msg = com.wait_for(2, 60.0)[-1]
    _, pos, quat = path_to_arrays(msg)
    assert abs(pos[-1, 0] - 0.6) < 0.1 and abs(pos[-1, 1] - 0.3) < 0.1  # the balanced stance: trunk ~3 cm behind
    assert abs(2.0 * math.atan2(quat[-1, 2], quat[-1, 3]) - 0.5) < 1e-6
    n_plans = len(com.messages)
    goal(math.nan, 0.0, 0.0)
    goal(1.0, 0.0, 0.0, frame="map")
    goal(1.0, 0.0, 0.0, qz=0.0, qw=0.0)  # not a unit quaternion
    m = diag.wait_for(1, TIMEOUT, predicate=lambda d: planner_values(d).get("goals_refused") == "3")[0]
    v = planner_values(m)
    assert v["goals_received"] == "4" and "unit quaternion" in v["last_goal_refusal"]
    assert v["goal"].startswith("0.6000, 0.3000")
    assert len(com.messages) == n_plans and planner.alive()


def test_malformed_goals_never_crash_the_planner(planner, probe):  # type: ignore[no-untyped-def]
    """NaN / inf / huge positions, zero, non-unit and tilted quaternions, other frames: each goal
    refused and counted, no plan published, the node alive."""
    import math

    from geometry_msgs.msg import PoseStamped

    from heeltoe_msgs_py.contract import TOPIC_GOAL_POSE

    com, diag, pub = planner_input(probe, TOPIC_GOAL_POSE, PoseStamped)
    nan, inf = math.nan, math.inf
    bad = [
        ("odom", (nan, 0.0), (0.0, 0.0, 0.0, 1.0)),
        ("odom", (0.0, inf), (0.0, 0.0, 0.0, 1.0)),
        ("odom", (-inf, 0.0), (0.0, 0.0, 0.0, 1.0)),
        ("odom", (1e300, 0.0), (0.0, 0.0, 0.0, 1.0)),  # out of reach: more steps than the planner takes
        ("odom", (1e6, -1e6), (0.0, 0.0, 0.0, 1.0)),
        ("odom", (1.0, 0.0), (0.0, 0.0, 0.0, 0.0)),
        ("odom", (1.0, 0.0), (0.0, 0.0, 0.7, 0.9)),
        ("odom", (1.0, 0.0), (nan, 0.0, 0.0, 1.0)),
        ("odom", (1.0, 0.0), (0.0, 1.0, 0.0, 0.0)),  # upside down
        ("base_link", (1.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
        ("map", (1.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
        ("odom", (0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),  # the stand pose: nothing to walk
    ]
    def counts(m: DiagnosticArray) -> tuple[str, str]:
        v = planner_values(m)
        return v.get("goals_received", ""), v.get("goals_refused", "")

    for i, (frame, (x, y), (qx, qy, qz, qw)) in enumerate(bad, start=1):  # one at a time: none lost in the queue
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.y = x, y
        msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w = qx, qy, qz, qw
        pub.publish(msg)
        diag.wait_for(1, 30.0, predicate=lambda m, i=i: counts(m) == (str(i), str(i)))
    assert len(com.messages) == 1 and planner.alive()


def test_malformed_and_stale_velocity_commands_are_dropped_and_counted(planner, probe):  # type: ignore[no-untyped-def]
    """/cmd_vel (issue #14): NaN / inf / huge components and a stamp beyond cmd_vel_timeout in the
    future are dropped and counted, a command older than cmd_vel_timeout counts as zero (counted
    as stale); the node stays alive and publishes no
    plan for them (nor for a valid command while no controller says it stands)."""
    import math
    import time

    from geometry_msgs.msg import TwistStamped

    from heeltoe_msgs_py.contract import TOPIC_CMD_VEL

    com, diag, pub = planner_input(probe, TOPIC_CMD_VEL, TwistStamped)

    def counts(m: DiagnosticArray) -> tuple[str, str, str]:
        v = planner_values(m)
        return v.get("cmd_vel_received", ""), v.get("cmd_vel_dropped", ""), v.get("cmd_vel_stale", "")

    cases = [((math.nan, 0.0, 0.0), 0.0, (1, 1, 0)), ((0.0, math.inf, 0.0), 0.0, (2, 2, 0)),
             ((0.0, 0.0, 1e6), 0.0, (3, 3, 0)), ((0.3, 0.0, 0.0), -10.0, (4, 3, 1)), ((0.3, 0.0, 0.0), 0.0, (5, 3, 1)),
             ((0.3, 0.0, 0.0), 1e6, (6, 4, 1))]  # stamped in the future: it would never go stale
    for (vx, vy, wz), age, want in cases:  # one at a time: none lost in the queue
        msg = TwistStamped()
        stamp = time.time() + age  # the node runs on the wall clock here (use_sim_time false)
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int((stamp % 1.0) * 1e9)
        msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = vx, vy, wz
        pub.publish(msg)
        diag.wait_for(1, 30.0, predicate=lambda m, w=want: counts(m) == tuple(str(v) for v in w))
    time.sleep(0.5)
    assert len(com.messages) == 1 and planner.alive()
