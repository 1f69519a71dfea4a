"""plan_payloads (issue #14 replan latency): the planner's four plan messages as CDR bytes built
with numpy decode to exactly the messages :func:`plan_messages` builds as objects."""

from __future__ import annotations

import numpy as np
import pytest
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

TYPES = (JointTrajectory, Path, Path, MarkerArray)


@pytest.fixture(scope="module")
def plans(robot, kin):
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.continuation import continuation_footsteps, continue_plan, splice_times
    from heeltoe_planner.plan import make_plan

    plan = make_plan(WalkParams(n_steps=4), robot, kinematics=kin)
    flat = make_plan(WalkParams(n_steps=2, heel_toe=False, step_length=0.5), robot, kinematics=kin, whole_body=False)
    k = splice_times(plan)[1][0]
    steps = continuation_footsteps(plan, k, plan.params, cmd=(0.3, 0.0, 0.2), n_steps=3, robot=robot)
    return plan, flat, continue_plan(plan, k, steps, kinematics=kin)


def _decoded(payloads):
    return [deserialize_message(b, T) for b, T in zip(payloads, TYPES)]


@pytest.mark.parametrize("seq", [None, 1, 12, 123, 4567])  # frame_id lengths: every alignment of the points
@pytest.mark.parametrize("which", [0, 1, 2])
def test_the_payloads_decode_to_the_messages_of_plan_messages(plans, which, seq) -> None:
    from heeltoe_planner.plan_topics import plan_messages, plan_payloads

    plan = plans[which]
    stamp = 1_766_658_000_123_456_789
    objects = plan_messages(plan, stamp, seq)
    # the objects through rclpy's serializer (float32 colours rounded as on the wire)
    want = _decoded([serialize_message(m) for m in objects])
    got = _decoded(plan_payloads(plan, stamp, seq))
    for a, b in zip(got, want):
        assert a == b
    assert len(got[0].points) == plan.t.size and got[0].header.frame_id == objects[0].header.frame_id
    assert len(got[3].markers[-1].points) == plan.t.size


def test_a_short_path_and_markers_without_a_zmp_strip_are_written_too() -> None:
    from heeltoe_msgs_py.plan_messages import arrays_to_path, footsteps_marker_array
    from heeltoe_planner.plan_wire import markers_payload, path_payload

    t = np.array([0.0, 0.01, 0.02])
    pos = np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]])
    msg = arrays_to_path(t, pos)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 8
    assert deserialize_message(path_payload(t, pos, None, 7_000_000_008), Path) == msg
    polys = [np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.7]])]
    for zmp in (None, np.zeros((0, 2)), pos):
        want = footsteps_marker_array([np.zeros((4, 2))], polys, zmp, frame_id="map")
        got = deserialize_message(markers_payload([np.zeros((4, 2))], polys, zmp, frame_id="map"), MarkerArray)
        assert got == deserialize_message(serialize_message(want), MarkerArray)
