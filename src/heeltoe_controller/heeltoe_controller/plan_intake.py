"""The controller node's plan intake, ROS-free: a plan arrives as three latched messages (joint
trajectory, ZMP path, CoM path); :class:`PlanIntake` tells when a new complete set of one plan is
there; :func:`reference_from_messages` converts and checks it (malformed messages are counted
per topic), with the plan identity of the trajectory's ``frame_id`` (:mod:`heeltoe_msgs_py.plan_id`);
:func:`update_refusal` decides whether a plan update can be spliced in at all.

A plan *update* (its frame_id names a splice time) is checked on the node's worker and spliced in
while WALKING at the next tick (:mod:`heeltoe_controller.splice`); one that disagrees with the
running plan, arrives late for its splice point or while not walking is dropped and counted
(``plan_updates_late`` / ``_refused``, ``last_update_refusal``): the robot walks on with its plan."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, NamedTuple

from heeltoe_controller.controller_config import PLAN_ZMP_MODELS
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_controller.splice import SpliceRefused
from heeltoe_msgs_py.contract import JOINT_NAMES
from heeltoe_msgs_py.plan_id import PlanId, parse_plan_id
from heeltoe_msgs_py.types import MessageError


class PlanReaders(NamedTuple):
    """How a plan's messages are read (the node gives :mod:`heeltoe_msgs_py.plan_messages`'
    readers; this module reads no message type itself): ``trajectory(msg, joint_names)`` ->
    (t, q, dq), ``path(msg)`` -> (t, positions, orientations); both raise :class:`MessageError`."""

    trajectory: Callable[..., tuple[Any, Any, Any]]
    path: Callable[..., tuple[Any, Any, Any]]


def plan_id(frame_id: str) -> PlanId:
    """The plan identity of a joint trajectory's frame_id (heeltoe_msgs_py.plan_id); a frame_id
    outside the grammar (another tool's) names no model and no sequence, as before issue #14."""
    try:
        return parse_plan_id(frame_id)
    except ValueError:
        return PlanId()


def trunk_model(pid: PlanId) -> str:
    """The trunk model a plan names, "" when it names none the controller knows."""
    return pid.model if pid.model in PLAN_ZMP_MODELS else ""


def mixes_plans(msgs: Iterable[Any]) -> bool:
    """Whether a set of plan messages mixes two plans: heeltoe's planner stamps the trajectory and
    both paths of one plan with one header stamp (its wall time when it planned,
    :func:`heeltoe_planner.plan_topics.plan_messages`).  A reader that matches while the planner publishes
    can get one plan's trajectory with the previous plan's paths; the set then waits for the rest
    of the new plan.  Messages without a stamp (zero, e.g. from other tools) are not compared."""
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in msgs}
    return (0, 0) not in stamps and len(stamps) > 1


class PlanIntake:
    """The newest message of each plan topic; :meth:`offer` answers the complete set once every
    topic has a message newer than those of the last set answered and they are one plan's."""

    def __init__(self, topics: Sequence[str], trajectory_topic: str) -> None:
        self.trajectory_topic = trajectory_topic
        self.msgs: dict[str, Any] = {}
        self.generation = {t: 0 for t in topics}
        self.built_generation: dict[str, int] = {}
        self.latest_trunk_model = ""  # the trunk model of the newest trajectory received

    def offer(self, topic: str, msg: Any) -> dict[str, Any] | None:
        """Keep ``msg`` of ``topic``; the set to build a reference from, or None (not yet)."""
        if topic == self.trajectory_topic:
            frame = str(getattr(getattr(msg, "header", None), "frame_id", "") or "")
            self.latest_trunk_model = trunk_model(plan_id(frame))
        self.msgs[topic] = msg
        self.generation[topic] += 1
        if len(self.msgs) == len(self.generation) and all(
            self.generation[t] > self.built_generation.get(t, 0) for t in self.generation
        ) and not mixes_plans(self.msgs.values()):
            self.built_generation = dict(self.generation)
            return dict(self.msgs)
        return None


def refused_until(state: str, why: str) -> str:
    """Until when a new plan refused with ``why`` (:meth:`PreviewController.reference_refusal`) waits."""
    return "a reset" if state == "FALLEN" else "the sensors are fresh again" if why == "while FAULT" else "the walk is done"


def reference_from_messages(robot: Any, kinematics: Any, msgs: Mapping[str, Any], topics: Sequence[str],
                            dropped: dict[str, int], read: PlanReaders) -> ReferenceTrajectory:
    """The reference of one plan's messages ``msgs`` (topic -> message; ``topics``: the joint
    trajectory's, the ZMP path's and the CoM path's names; ``read``: their readers), with the plan identity of the
    trajectory's frame_id (trunk model, sequence number, splice time).  A malformed message is
    counted in ``dropped`` and raises :class:`MessageError` naming its topic."""
    traj, zmp, com = topics

    def convert(topic: str, fn: Any, *args: Any) -> Any:
        try:
            return fn(msgs[topic], *args)
        except MessageError as err:
            dropped[topic] += 1
            raise MessageError(f"{topic}: {err}") from err

    t, q, dq = convert(traj, read.trajectory, JOINT_NAMES)
    tz, pz, _ = convert(zmp, read.path)
    tc, pc, qc = convert(com, read.path)
    ref = ReferenceTrajectory.from_topics(robot, t, q, dq, tz, pz, tc, pc, qc, kinematics)
    pid = plan_id(str(msgs[traj].header.frame_id or ""))
    ref.trunk_model = trunk_model(pid)  # which trunk model planned it
    ref.plan_seq, ref.splice_time = pid.seq, pid.splice_time
    return ref


def update_refusal(state: str, seq: int | None) -> SpliceRefused | None:
    """Why a plan update (sequence number ``seq``) that arrives in ``state`` (not IDLE) is refused:
    only a walk takes updates (late once it is DONE), else None."""
    if state == "WALKING":
        return None
    return SpliceRefused("late" if state == "DONE" else "refused",
                         f"update {seq} arrived while {state}: the robot keeps its plan")
