"""plan_messages with a base plan (issue #14's replan latency): a continuation's messages reuse
the running plan's point objects for the samples both share, and are the same messages."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from heeltoe_msgs_py.conversions import sec_to_duration
from heeltoe_msgs_py.plan_messages import arrays_to_joint_trajectory, arrays_to_path, common_prefix


@pytest.fixture(scope="module")
def plans(robot, kin):
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.continuation import continuation_footsteps, continue_plan, splice_times
    from heeltoe_planner.plan import make_plan

    plan = make_plan(WalkParams(n_steps=4), robot, kinematics=kin)
    k = splice_times(plan)[1][0]
    steps = continuation_footsteps(plan, k, plan.params, cmd=(0.3, 0.0, 0.2), n_steps=3, robot=robot)
    return plan, continue_plan(plan, k, steps, kinematics=kin)


def test_an_update_reuses_the_running_plans_points_and_its_messages_are_the_same(plans) -> None:
    from heeltoe_planner.plan_topics import plan_messages

    committed, update = plans
    base_msgs = plan_messages(committed, 123, 1)
    fresh = plan_messages(update, 456, 2)
    reused = plan_messages(update, 456, 2, base=(committed, base_msgs))
    for a, b in zip(fresh, reused):  # every field (CDR bytes differ in their uninitialised padding)
        assert a == b
        assert len(serialize_message(a)) == len(serialize_message(b))
    n = common_prefix((update.t, committed.t), (update.q, committed.q), (update.dq, committed.dq))
    splice = float(update.summary["splice_time_s"])
    assert 0 < n < len(update.t) and update.t[n - 1] >= splice - 0.02  # the shared past up to about the splice
    assert reused[0].points[n - 1] is base_msgs[0].points[n - 1]  # reused, not rebuilt
    assert reused[0].points[n] is not base_msgs[0].points[min(n, len(base_msgs[0].points) - 1)]
    assert reused[1].poses[0] is base_msgs[1].poses[0] and reused[2].poses[0] is base_msgs[2].poses[0]


def test_common_prefix_stops_at_the_first_differing_sample() -> None:
    a = np.arange(20.0).reshape(10, 2)
    b = a.copy()
    assert common_prefix((a, b)) == 10
    b[6, 1] += 1e-12
    assert common_prefix((a, b)) == 6
    assert common_prefix((a, b), (np.arange(10.0), np.r_[0.0, np.arange(1.0, 10.0) + 1])) == 1
    assert common_prefix((a, b[:4])) == 4  # the shorter one's length at most


def test_times_round_to_the_nanosecond_as_sec_to_duration() -> None:
    t = np.sort(np.random.default_rng(0).uniform(0.0, 90.0, 200))
    traj = arrays_to_joint_trajectory(t, np.zeros((t.size, 12)))
    path = arrays_to_path(t, np.zeros((t.size, 2)))
    for i, ti in enumerate(t):
        d = sec_to_duration(float(ti))
        assert (traj.points[i].time_from_start.sec, traj.points[i].time_from_start.nanosec) == (d.sec, d.nanosec)
        assert (path.poses[i].header.stamp.sec, path.poses[i].header.stamp.nanosec) == (d.sec, d.nanosec)
        assert path.poses[i].pose.orientation.w == 1.0 and path.poses[i].pose.position.z == 0.0
