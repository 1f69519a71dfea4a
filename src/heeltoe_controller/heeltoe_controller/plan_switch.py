"""Which plan and config the controller node brings its controller to, ROS-free: the plan it
wants (a new target plan is refused while WALKING, FAULT or FALLEN: the old plan stays) and the
one preparation job at a time that computes gains and grids off the tick (on the node's worker).

:class:`PlanSwitch` is the node's whole plan bookkeeping: a complete set of plan messages is
built into a reference on the worker (:meth:`PlanSwitch.build`; a plan whose trunk model
contradicts ``plan_zmp_model`` is kept aside and taken once the parameter fits it), a plan
*update* is checked there and offered at the next tick (:meth:`PlanSwitch.offer_pending`,
:mod:`heeltoe_controller.splice`), and :meth:`PlanSwitch.bring` brings the controller to
(target config, target plan) between ticks, counting plans taken, refused (once per plan) and
rejected in the node's :class:`heeltoe_controller.node_diagnostics.NodeCounters`."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from typing import Any, Protocol

from heeltoe_controller.controller_config import ControllerConfig, ControllerError, plan_model_conflict
from heeltoe_controller.node_diagnostics import NodeCounters
from heeltoe_controller.plan_intake import PlanReaders, reference_from_messages, refused_until, update_refusal
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_controller.splice import PlanUpdate, SpliceRefused, SpliceStats, offer, prepare_update
from heeltoe_msgs_py.types import MessageError


def wanted_reference(ctrl: Any, target: Any) -> tuple[Any, str | None]:
    """(the reference the controller should run, why ``target`` is refused or None): the target
    unless the controller refuses a new plan now (:meth:`PreviewController.reference_refusal`)."""
    if target is None or target is ctrl.reference:
        return ctrl.reference, None
    why = ctrl.reference_refusal()  # WALKING, FAULT, FALLEN: deferred, the old plan stays
    return (ctrl.reference, why) if why is not None else (target, None)


class Preparation:
    """One preparation job at a time for a key (config, reference): :meth:`poll` submits it, and
    answers the finished job of that key once (the reference compared by identity)."""

    def __init__(self, submit: Callable[..., Future[Any]]) -> None:
        self._submit = submit
        self.job: Future[Any] | None = None
        self.key: tuple[Any, Any] | None = None

    def poll(self, key: tuple[Any, Any], prepare: Callable[[Any, Any], Any]) -> Future[Any] | None:
        """The finished job of ``key`` (taken), else None: submitted now, still running, or another
        key's job is running (the next poll submits for the newest key)."""
        job = self.job
        if job is not None and self.key is not None and self.key[0] == key[0] and self.key[1] is key[1]:
            if not job.done():
                return None
            self.job = None
            return job
        if job is not None and not job.done():
            return None
        self.key = key
        self.job = self._submit(prepare, key[0], key[1])
        return None


class Log(Protocol):
    """What :class:`PlanSwitch` logs to (an rclpy logger, a :class:`logging.Logger`)."""

    def info(self, message: str) -> Any: ...

    def warning(self, message: str) -> Any: ...

    def error(self, message: str) -> Any: ...


class PlanSwitch:
    """The plan the node wants run (``target``) and how the controller gets there (see the module
    docstring).  :meth:`build` and :meth:`built` run on the node's worker thread, the rest on the
    executor thread between ticks; each field is written by one assignment."""

    def __init__(self, submit: Callable[..., Future[Any]], counters: NodeCounters, log: Log, read: PlanReaders) -> None:
        self.read = read  # the plan messages' readers (heeltoe_controller.plan_intake.PlanReaders)
        self.target: ReferenceTrajectory | None = None
        self.conflicting: ReferenceTrajectory | None = None  # newest plan refused for its trunk model
        self.refused: ReferenceTrajectory | None = None  # the target plan last refused (logged once)
        self.splice = SpliceStats()  # plan updates (heeltoe_controller.splice)
        self.pending_update: PlanUpdate | None = None  # checked off the tick, offered at the next tick
        self.prep = Preparation(submit)  # gains and grids off the tick, one job at a time
        self.n = counters
        self.log = log

    def config_changed(self, config: ControllerConfig) -> None:
        """New parameters: the newest plan refused for its trunk model becomes the target if it fits now."""
        pending = self.conflicting
        if pending is not None and not plan_model_conflict(config, pending):
            self.target = pending
            self.conflicting = None
            self.n.plan_error = ""

    def build(self, robot: Any, ctrl: Any, config: Callable[[], ControllerConfig], msgs: Mapping[str, Any],
              topics: Sequence[str]) -> ReferenceTrajectory:
        """Worker thread: one plan's messages -> its reference (and its control grid); a plan
        update is checked here and kept for :meth:`offer_pending` (or refused and counted).
        ``config()``: the node's current config."""
        ref = reference_from_messages(robot, ctrl.kinematics, msgs, topics, self.n.dropped, self.read)
        why = plan_model_conflict(config(), ref)
        if why:
            self.conflicting = ref  # taken if plan_zmp_model is changed to fit it
            raise ControllerError(why)
        self.conflicting = None
        if ref.splice_time is not None and ctrl.state != "IDLE":
            try:
                refused = update_refusal(ctrl.state, ref.plan_seq)
                if refused is not None:
                    raise refused
                self.pending_update = prepare_update(ctrl, ref, ref.splice_time, seq=ref.plan_seq or 0)
            except SpliceRefused as err:
                self.splice.received += 1
                self.splice.count(err)
                self.log.warning(f"plan update refused ({err.kind}): {err}")
            return ref
        ctrl.prepare(config(), ref)  # fills the reference's grid cache off the tick
        return ref

    def built(self, fut: Future[ReferenceTrajectory], ctrl: Any) -> None:
        """Worker thread (done callback of :meth:`build`): the new target plan (one assignment);
        an update is spliced in by :meth:`offer_pending`, or dropped."""
        n = self.n
        try:
            ref = fut.result()
            if ref.splice_time is None or ctrl.state == "IDLE":
                self.target = ref
            n.plan_error = ""
        except MessageError as err:
            n.plan_error = f"plan dropped: {err}"
        except Exception as err:  # noqa: BLE001 - reported, the old plan stays
            n.plan_error = f"plan refused: {err}"
        if n.plan_error:
            n.plans_rejected += 1  # an unusable plan (topics that disagree, malformed, ...)
            self.log.error(n.plan_error)

    def offer_pending(self, ctrl: Any) -> bool:
        """Between two ticks: splice a checked plan update in, or refuse it (counted); True if
        there was one (the planner follows which plan runs: the node publishes its diagnostics)."""
        upd = self.pending_update
        if upd is None:
            return False
        self.pending_update = None
        if offer(ctrl, upd, self.splice):
            self.target = upd.prepared.reference
            self.refused = None
            self.log.info(f"plan update {upd.seq} spliced in at t = {upd.splice_time:.3f} s (plan tick {upd.splice_tick})")
        else:
            self.log.warning(f"plan update {upd.seq} refused: {self.splice.last_reason}")
        return True

    def bring(self, ctrl: Any, config: ControllerConfig) -> ControllerConfig | None:
        """Bring ``ctrl`` to (``config``, the wanted plan), prepared off the tick; the config it
        now runs when a prepared job was taken (the node's timer follows its rate), else None."""
        target = self.target
        want_ref, why = wanted_reference(ctrl, target)
        if why is not None and self.refused is not target:  # once per plan (and counted)
            self.refused = target
            self.n.plans_refused += 1
            self.log.warning(f"a new plan arrived {why}: refused until {refused_until(ctrl.state, why)}")
        key = (config, want_ref)
        if ctrl.config == key[0] and ctrl.reference is key[1]:
            return None
        job = self.prep.poll(key, ctrl.prepare)
        if job is None:
            return None
        try:
            prepared = job.result()
        except Exception as err:  # noqa: BLE001 - a plan/config the controller cannot use
            self.log.error(f"preparing the controller failed: {err}")
            self.n.plan_error = str(err)
            if key[1] is self.target and key[1] is not ctrl.reference:
                self.target = ctrl.reference
            return None
        try:
            if prepared.reference is not ctrl.reference:
                ctrl.set_reference(prepared)
                self.n.plans_taken += 1
                self.refused = None
                self.log.info(
                    f"plan taken: {prepared.reference.t.size if prepared.reference else 0} samples, "
                    f"{prepared.reference.duration if prepared.reference else 0:.2f} s"
                )
            else:
                ctrl.apply(prepared)
        except ControllerError as err:
            self.log.warning(str(err))
            return None
        return prepared.config
