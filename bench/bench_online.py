"""Online walking benchmark (issue #14 receding horizon), in process (no ROS, no transport).

* ``online.continue_plan_ms_p50`` / ``_p99``: the planner's work per plan update --
  :func:`heeltoe_planner.continuation.continue_plan` (3 whole-body passes) of the table 7.1 plan
  at each of its step boundaries with a velocity command (0.4 m/s, 0.1 rad/s; 3 steps ahead, then
  rest).  The node's command-to-publish latency adds the message conversion and the wait for
  the worker (its ``replan_ms_p50/_p99`` diagnostics); this is the planning part only.
* ``online.splice_jump_rad.<case>``: the largest tick-to-tick change of any commanded joint
  position within [-0.1, +0.3] s of the splice, walking the table 7.1 plan on PyBullet
  (tools/closed_loop.py) and splicing in, at DS_2, a continuation with step_length 0.45 m
  (``shorter``) or a turn (v_x 0.3 m/s, ω_z 0.3 rad/s: ``turn``); ``online.fixed_plan_max_step_rad``:
  the fixed plan's own largest sample-to-sample change (the acceptance bound);
  ``online.<case>.fell`` (0/1) and ``online.<case>.zmp_rms_{x,y}_mm``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run() -> dict[str, Any]:
    sys.path.insert(0, str(ROOT / "tools"))
    import closed_loop  # type: ignore[import-not-found]

    from heeltoe_controller.reference import ReferenceTrajectory
    from heeltoe_controller.splice import SpliceStats, offer, prepare_update
    from heeltoe_msgs_py.robot import load_robot
    from heeltoe_planner.continuation import continuation_footsteps, continue_plan, splice_times
    from heeltoe_planner.kinematics import RobotKinematics
    from heeltoe_planner.params import WalkParams
    from heeltoe_planner.plan import make_plan

    robot = load_robot()
    kin = RobotKinematics(robot)
    plan = make_plan(WalkParams(), robot, kinematics=kin)
    out: dict[str, Any] = {}
    times = []
    for k, _ in splice_times(plan)[:-1]:
        tic = time.perf_counter()
        steps = continuation_footsteps(plan, k, plan.params, cmd=(0.4, 0.0, 0.1), n_steps=3, robot=robot)
        continue_plan(plan, k, steps, kinematics=kin)
        times.append(1e3 * (time.perf_counter() - tic))
    out["online.continue_plan_ms_p50"] = round(float(np.percentile(times, 50)), 1)
    out["online.continue_plan_ms_p99"] = round(float(np.percentile(times, 99)), 1)
    own = float(np.max(np.abs(np.diff(plan.q, axis=0))))
    out["online.fixed_plan_max_step_rad"] = round(own, 4)
    t_s = dict(splice_times(plan))[2]
    cases: tuple[tuple[str, float, tuple[float, float, float]], ...] = (
        ("shorter", 0.45, (0.45, 0.0, 0.0)), ("turn", plan.params.step_length, (0.3, 0.0, 0.3)),
    )
    for case, step_length, cmd in cases:
        p2 = replace(plan.params, step_length=step_length)
        new = continue_plan(plan, 2, continuation_footsteps(plan, 2, p2, cmd=cmd, n_steps=4, robot=robot), p2,
                            kinematics=kin)
        ref = ReferenceTrajectory.from_plan(new, robot, kin)
        stats = SpliceStats()
        done: dict[str, Any] = {}

        def hook(ctrl: Any, t: float, ref: Any = ref, stats: Any = stats, done: dict[str, Any] = done) -> None:
            if not done and ctrl.state == "WALKING" and t >= closed_loop.SETTLE_S + t_s - 0.5 - 1e-9:
                done["ok"] = offer(ctrl, prepare_update(ctrl, ref, t_s, seq=1), stats)

        res = closed_loop.run({}, {}, plan=plan, tick_hook=hook)
        c = res["_commands"]
        step = np.max(np.abs(np.diff(c[:, 1:], axis=0)), axis=1)
        tt = c[1:, 0]
        t_abs = closed_loop.SETTLE_S + t_s
        near = (tt >= t_abs - 0.1) & (tt <= t_abs + 0.3)
        out[f"online.splice_jump_rad.{case}"] = round(float(step[near].max()), 4)
        out[f"online.{case}.applied"] = int(bool(done.get("ok")))
        out[f"online.{case}.fell"] = int(res["fell_at"] is not None)
        out[f"online.{case}.zmp_rms_x_mm"], out[f"online.{case}.zmp_rms_y_mm"] = res["zmp_rms_mm"]
    return out
