"""The planner's four topics of one plan (the joint trajectory, the reference ZMP and trunk
paths, the footstep markers): as ROS message objects, :func:`plan_messages` (the tests and the
fault harness build plans with it), and as the same messages serialized, :func:`plan_payloads`
(what the planner node publishes: built from the arrays, :mod:`heeltoe_planner.plan_wire`).
ROS message types, no node.
"""

from __future__ import annotations

from typing import Any

from nav_msgs.msg import Path
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from heeltoe_msgs_py.contract import JOINT_NAMES
from heeltoe_msgs_py.plan_messages import arrays_to_joint_trajectory, arrays_to_path, footsteps_marker_array
from heeltoe_planner.plan import Plan


def plan_messages(
    plan: Plan, stamp_ns: int = 0, seq: int | None = None, base: tuple[Plan, Any] | None = None
) -> tuple[JointTrajectory, Path, Path, MarkerArray]:
    """The four planner topics' messages of one plan.  The joint trajectory and the two paths carry
    one header stamp, ``stamp_ns`` (the node: the wall time it planned at), so that a reader can tell
    a complete plan from a set that mixes two (the controller builds only a set of one stamp).
    The joint trajectory's frame_id names the plan (:mod:`heeltoe_msgs_py.plan_id`): its trunk
    model, the sequence number ``seq`` and, for a continuation, its splice time.

    ``base = (plan, messages)``: a plan this one continues, and its messages.  The samples both
    plans share from the start (exactly equal: :func:`heeltoe_msgs_py.plan_messages.common_prefix`;
    a continuation's samples up to its splice are the running plan's) take ``base``'s point
    objects instead of being built again, so that an update costs what its new samples cost, not
    what the whole walk so far does (issue #14's replan latency).  The messages are the same."""
    from heeltoe_msgs_py.plan_id import format_plan_id
    from heeltoe_msgs_py.plan_messages import common_prefix
    from heeltoe_planner.support_polygon import phase_polygons

    n_traj = n_zmp = n_com = 0
    if base is not None:
        old, (old_traj, old_zmp, old_com, old_markers) = base
        n_traj = common_prefix((plan.t, old.t), (plan.q, old.q), (plan.dq, old.dq))
        n_zmp = common_prefix((plan.t, old.t), (plan.zmp, old.zmp))
        n_com = common_prefix((plan.t, old.t), (plan.trunk_pos, old.trunk_pos), (plan.trunk_quat, old.trunk_quat))
    traj = arrays_to_joint_trajectory(plan.t, plan.q, plan.dq, JOINT_NAMES,
                                      reuse=(old_traj, n_traj) if base is not None else None)
    # which trunk model produced the plan (whole_body | three_mass): the controller checks its
    # plan_zmp_model against it; then the plan's sequence number and splice time
    splice = plan.summary.get("splice_time_s")
    traj.header.frame_id = format_plan_id(
        str(plan.summary.get("trunk_model", "")), seq, None if splice is None else float(splice)
    )
    zmp = arrays_to_path(plan.t, plan.zmp, reuse=(old_zmp, n_zmp) if base is not None else None)
    com = arrays_to_path(plan.t, plan.trunk_pos, plan.trunk_quat, reuse=(old_com, n_com) if base is not None else None)
    for msg in (traj, zmp, com):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    mode = "thesis" if plan.params.heel_toe else "hull"
    markers = footsteps_marker_array(plan.footprints(), phase_polygons(plan.gait, mode=mode), plan.zmp,
                                     reuse_zmp=(old_markers, n_zmp) if base is not None else None)
    return traj, zmp, com, markers


def plan_payloads(plan: Plan, stamp_ns: int = 0, seq: int | None = None) -> tuple[bytes, bytes, bytes, bytes]:
    """The serialized CDR bytes of :func:`plan_messages` ``(plan, stamp_ns, seq)``, built from
    the plan's arrays (:mod:`heeltoe_planner.plan_wire`: a few ms instead of a Python object per
    sample); what the planner node publishes."""
    from heeltoe_msgs_py.plan_id import format_plan_id
    from heeltoe_planner.plan_wire import joint_trajectory_payload, markers_payload, path_payload
    from heeltoe_planner.support_polygon import phase_polygons

    splice = plan.summary.get("splice_time_s")
    frame = format_plan_id(str(plan.summary.get("trunk_model", "")), seq, None if splice is None else float(splice))
    traj = joint_trajectory_payload(plan.t, plan.q, plan.dq, stamp_ns, frame)
    zmp = path_payload(plan.t, plan.zmp, None, stamp_ns)
    com = path_payload(plan.t, plan.trunk_pos, plan.trunk_quat, stamp_ns)
    mode = "thesis" if plan.params.heel_toe else "hull"
    return traj, zmp, com, markers_payload(plan.footprints(), phase_polygons(plan.gait, mode=mode), plan.zmp)


__all__ = ["plan_messages", "plan_payloads"]
