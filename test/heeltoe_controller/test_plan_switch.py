"""The controller node's plan bookkeeping (:class:`heeltoe_controller.plan_switch.PlanSwitch`), in
process with a real controller and plan: a plan set is built and taken between ticks, a new plan
is refused (once, counted) while walking and taken once the walk is done, a plan whose trunk
model contradicts ``plan_zmp_model`` is kept aside until the parameter fits, a plan update while
not walking is refused and counted."""

from __future__ import annotations

import dataclasses
from concurrent.futures import Future
from typing import Any

import pytest
from controller_fakes import Log

from heeltoe_controller.controller import PreviewController
from heeltoe_controller.controller_config import ControllerConfig, ControllerError
from heeltoe_controller.node_diagnostics import NodeCounters
from heeltoe_controller.plan_intake import PlanReaders
from heeltoe_controller.plan_switch import PlanSwitch
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import WalkParams
from heeltoe_msgs_py.plan_messages import joint_trajectory_to_arrays, path_to_arrays
from heeltoe_planner.plan import make_plan
from heeltoe_planner.plan_topics import plan_messages

TOPICS = ("traj", "zmp", "com")
CFG = ControllerConfig(plan_zmp_model="three_mass")  # the plan below: three-mass trunk (fast to make)


def submit_now(fn: Any, *args: Any) -> Future[Any]:
    """A worker that runs the job at once (the node's runs it on its own thread)."""
    fut: Future[Any] = Future()
    try:
        fut.set_result(fn(*args))
    except Exception as err:  # noqa: BLE001 - handed to the future, as a pool does
        fut.set_exception(err)
    return fut


@pytest.fixture(scope="module")
def robot() -> Any:
    return load_robot()


@pytest.fixture(scope="module")
def plan(robot: Any) -> Any:
    return make_plan(WalkParams(n_steps=2), robot, whole_body=False)


def _msgs(plan: Any, frame_id: str | None = None) -> dict[str, Any]:
    traj, zmp, com, _ = plan_messages(plan, 5)
    if frame_id is not None:
        traj.header.frame_id = frame_id
    return dict(zip(TOPICS, (traj, zmp, com), strict=True))


def _build(sw: PlanSwitch, robot: Any, ctrl: PreviewController, config: ControllerConfig, msgs: dict[str, Any]) -> None:
    """What the node does with a complete plan set: build on the worker, then the done callback."""
    fut = submit_now(sw.build, robot, ctrl, lambda: config, msgs, TOPICS)
    sw.built(fut, ctrl)


def _switch() -> tuple[PlanSwitch, NodeCounters, Log]:
    n, log = NodeCounters(topics=TOPICS), Log()
    return PlanSwitch(submit_now, n, log, PlanReaders(joint_trajectory_to_arrays, path_to_arrays)), n, log


def _running(robot: Any, plan: Any) -> tuple[PreviewController, PlanSwitch, NodeCounters, Log]:
    """A controller that has taken ``plan`` (IDLE) and its plan switch."""
    ctrl = PreviewController(robot, None, CFG)
    sw, n, log = _switch()
    _build(sw, robot, ctrl, CFG, _msgs(plan))
    sw.bring(ctrl, CFG)
    sw.bring(ctrl, CFG)
    assert ctrl.reference is not None
    return ctrl, sw, n, log


def test_a_plan_is_built_and_taken_between_ticks(robot: Any, plan: Any) -> None:
    cfg = CFG
    ctrl = PreviewController(robot, None, cfg)
    sw, n, log = _switch()
    _build(sw, robot, ctrl, cfg, _msgs(plan))
    assert sw.target is not None and ctrl.reference is None and n.plan_error == ""
    assert sw.bring(ctrl, cfg) is None  # submitted (the worker: done at once)
    assert sw.bring(ctrl, cfg) == cfg and ctrl.reference is sw.target  # taken
    assert n.plans_taken == 1 and log.lines[-1][1].startswith("plan taken: ")
    assert sw.bring(ctrl, cfg) is None and n.plans_taken == 1  # nothing left to do


def test_a_new_plan_is_refused_once_while_walking_and_taken_when_done(robot: Any, plan: Any) -> None:
    cfg = CFG
    ctrl, sw, n, log = _running(robot, plan)
    first = ctrl.reference
    ctrl.start(0.0)
    assert ctrl.state == "WALKING"
    _build(sw, robot, ctrl, cfg, _msgs(plan))
    assert sw.target is not first
    for _ in range(3):
        assert sw.bring(ctrl, cfg) is None
    assert n.plans_refused == 1 and ctrl.reference is first  # counted and logged once
    assert [line for line in log.lines if "refused until the walk is done" in line[1]] == [
        ("warning", "a new plan arrived while WALKING: refused until the walk is done")]
    ctrl.reset()  # IDLE again: the new plan is taken
    sw.bring(ctrl, cfg)
    sw.bring(ctrl, cfg)
    assert ctrl.reference is sw.target and n.plans_taken == 2


def test_a_plan_of_another_trunk_model_waits_for_the_parameter(robot: Any, plan: Any) -> None:
    cfg = dataclasses.replace(CFG, plan_zmp_model="whole_body")
    ctrl = PreviewController(robot, None, cfg)
    sw, n, log = _switch()
    _build(sw, robot, ctrl, cfg, _msgs(plan, "three_mass;seq=3"))
    assert sw.target is None and sw.conflicting is not None
    assert n.plans_rejected == 1 and n.plan_error.startswith("plan refused: plan_zmp_model = 'whole_body'")
    assert log.lines[-1][0] == "error"
    sw.config_changed(cfg)  # still contradicts it
    assert sw.target is None
    fitting = dataclasses.replace(cfg, plan_zmp_model="three_mass")
    sw.config_changed(fitting)
    assert sw.target is not None and sw.target.plan_seq == 3 and sw.conflicting is None and n.plan_error == ""


def test_an_update_while_not_walking_is_refused_and_counted(robot: Any, plan: Any) -> None:
    cfg = CFG
    ctrl, sw, n, log = _running(robot, plan)
    ctrl.set_fault("test", 0.0)  # not IDLE, not walking
    target = sw.target
    _build(sw, robot, ctrl, cfg, _msgs(plan, "three_mass;seq=4;splice=1.000"))
    assert sw.pending_update is None and sw.target is target  # the update is dropped
    assert (sw.splice.received, sw.splice.refused, sw.splice.late) == (1, 1, 0)
    assert "update 4 arrived while FAULT" in sw.splice.last_reason
    assert not sw.offer_pending(ctrl)  # nothing to offer


def test_a_failed_preparation_is_reported_and_the_old_plan_stays(robot: Any, plan: Any) -> None:
    cfg = CFG
    ctrl = PreviewController(robot, None, cfg)
    sw, n, log = _switch()
    _build(sw, robot, ctrl, cfg, _msgs(plan))

    def fail(config: Any, ref: Any) -> Any:
        raise ControllerError("no gains")

    ctrl.prepare = fail  # type: ignore[method-assign]
    sw.bring(ctrl, cfg)
    assert sw.bring(ctrl, cfg) is None
    assert n.plan_error == "no gains" and sw.target is None and ctrl.reference is None
    assert log.lines[-1] == ("error", "preparing the controller failed: no gains")
