"""Splicing a plan update into a running walk (issue #14 receding horizon), in process with PyBullet.

heeltoe_walk.episode.in_process_walk (planner core -> controller core -> PyBullet backend, no ROS): the
table 7.1 plan walks; 0.5 s before the start of its DS_2 a continuation (heeltoe_planner.
continuation) is prepared off the tick and offered (heeltoe_controller.splice) -- once with a
shorter step_length (0.45 m), once with a yaw turn (v_x 0.3 m/s, ω_z 0.3 rad/s) -- and the
robot walks on it to rest.  Checked: the update is applied, no fall, and the largest
tick-to-tick change of the joint commands around the splice stays below the fixed plan's own
largest sample-to-sample change.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from heeltoe_walk.constants import SETTLE_S
from heeltoe_walk.episode import in_process_walk

K = 2  # splice at the start of DS_2
OFFER_LEAD = 0.5  # [s] the update is offered this long before the splice


@pytest.fixture(scope="module")
def setup() -> dict[str, Any]:
    from heeltoe_model.kinematics import RobotKinematics
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.continuation import splice_times
    from heeltoe_planner.plan import make_plan

    robot = load_robot()
    kin = RobotKinematics(robot)
    plan = make_plan(WalkParams(), robot, kinematics=kin)
    return {"robot": robot, "kin": kin, "plan": plan, "t_s": dict(splice_times(plan))[K]}


def _spliced_walk(setup: dict[str, Any], params_kw: dict[str, Any], cmd: tuple[float, float, float]) -> dict[str, Any]:
    from heeltoe_controller.reference import ReferenceTrajectory
    from heeltoe_controller.splice import SpliceStats, offer, prepare_update
    from heeltoe_planner.continuation import continuation_footsteps, continue_plan

    robot, kin, plan, t_s = setup["robot"], setup["kin"], setup["plan"], setup["t_s"]
    p2 = replace(plan.params, **params_kw)
    steps = continuation_footsteps(plan, K, p2, cmd=cmd, n_steps=4, robot=robot)
    new = continue_plan(plan, K, steps, p2, kinematics=kin)
    ref = ReferenceTrajectory.from_plan(new, robot, kin)
    stats = SpliceStats()
    done: dict[str, Any] = {}

    def hook(ctrl: Any, t: float) -> None:
        if not done and ctrl.state == "WALKING" and t >= SETTLE_S + t_s - OFFER_LEAD - 1e-9:
            done["update"] = prepare_update(ctrl, ref, t_s, seq=1)
            done["applied"] = offer(ctrl, done["update"], stats)

    res = in_process_walk(plan, tick_hook=hook)
    return {"episode": res, "stats": stats, "new": new, "applied": done.get("applied")}


@pytest.fixture(scope="module")
def shorter(setup: dict[str, Any]) -> dict[str, Any]:
    return _spliced_walk(setup, {"step_length": 0.45}, (0.45, 0.0, 0.0))


@pytest.fixture(scope="module")
def turn(setup: dict[str, Any]) -> dict[str, Any]:
    return _spliced_walk(setup, {}, (0.3, 0.0, 0.3))


@pytest.mark.parametrize("case", ["shorter", "turn"])
def test_a_spliced_update_walks_without_a_fall_or_a_jump(
    case: str, setup: dict[str, Any], request: pytest.FixtureRequest
) -> None:
    res = request.getfixturevalue(case)
    st = res["stats"]
    assert res["applied"] and (st.applied, st.late, st.refused) == (1, 0, 0), st
    ep = res["episode"]
    assert ep.fell_at is None
    own = float(np.max(np.abs(np.diff(setup["plan"].q, axis=0))))  # the fixed plan's largest step [rad]
    c = ep.commands
    t = c[1:, 0]
    step = np.max(np.abs(np.diff(c[:, 1:], axis=0)), axis=1)
    t_abs = SETTLE_S + setup["t_s"]
    near = (t >= t_abs - 0.1) & (t <= t_abs + 0.3)
    print(f"{case}: splice-window max step {step[near].max():.4f} rad, fixed plan's own {own:.4f} rad, "
          f"ZMP RMS {ep.figures['zmp_rms_mm']} mm")
    assert step[near].max() < own
    assert step.max() < 1.2 * own  # and nowhere else a jump either
    # it walked the update: the walk ends where the new plan does
    assert c[-1, 0] > t_abs + 2.0
    assert ep.figures["zmp_rms_mm"][0] < 25.0 and ep.figures["zmp_rms_mm"][1] < 25.0


def test_the_turn_turns(turn: dict[str, Any]) -> None:
    new = turn["new"]
    yaw = 2.0 * np.arctan2(new.trunk_quat[-1, 2], new.trunk_quat[-1, 3])
    assert yaw > 0.5
