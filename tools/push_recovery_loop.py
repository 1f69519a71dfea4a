#!/usr/bin/env python3
"""In-process push recovery by stepping (issue #15): tools/closed_loop.py's loop plus the nodes'
step adjustment path, no ROS -- for experiments on why a push is (not) recovered.

After every tick the controller's step watch (:class:`heeltoe_controller.step_request.StepWatch`,
as the controller node runs it) may ask for a moved footstep; the request is planned by
:func:`heeltoe_planner.step_adjust.recovery_update` (as the planner node does) and offered to
the controller (:mod:`heeltoe_controller.splice`) ``--delay`` s of sim time after the request
(the node's planning latency; the node drops an update whose splice is less than
``RECOVERY_MARGIN`` ahead when it is planned: so is this loop's).

    .venv/bin/python tools/push_recovery_loop.py --push 5.15:250,0 [--off] [--steps 4]

Prints one JSON line: the fall time (or None), the final error, every request and update.
``step_adjustment`` off (``--off``) also turns ``swing_fade_max_rate`` off, as the controller
node does.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

DELAY = 0.05  # [s] sim time from a request to its update being offered (planner latency)


def run(push: tuple[float, float, float] | None, steps: int = 4, enabled: bool = True, delay: float = DELAY,
        ctrl_kw: dict[str, Any] | None = None, verbose: bool = False,
        max_adjustment: float | None = None, tail: float = 0.5) -> dict[str, Any]:
    import closed_loop  # type: ignore[import-not-found]

    from heeltoe_controller.reference import ReferenceTrajectory
    from heeltoe_controller.splice import SpliceRefused, SpliceStats, offer, prepare_update
    from heeltoe_controller.step_adjust import MAX_ADJUSTMENT, StepAdjustConfig, StepMonitor
    from heeltoe_controller.step_request import StepWatch, request_message
    from heeltoe_model.kinematics import RobotKinematics
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import PlanningError, WalkParams
    from heeltoe_planner.plan import make_plan
    from heeltoe_planner.step_adjust import RECOVERY_MARGIN, recovery_update

    robot = load_robot()
    kin = RobotKinematics(robot)
    plan = make_plan(WalkParams(n_steps=steps), robot, kinematics=kin)
    kw = dict(ctrl_kw or {})
    if not enabled:
        kw["swing_fade_max_rate"] = 0.0  # as the controller node: part of step adjustment
    max_adjustment = MAX_ADJUSTMENT if max_adjustment is None else max_adjustment
    watch = StepWatch(StepMonitor(robot, StepAdjustConfig(enabled=enabled, max_adjustment=max_adjustment)))
    stats = SpliceStats()
    state: dict[str, Any] = {"plan": plan, "t0": None, "pending": None, "seq": 0}
    log: list[dict[str, Any]] = []

    def tick_hook(ctrl: Any, t: float) -> None:
        if state["t0"] is None and ctrl.state == "WALKING":
            state["t0"] = t
        pend = state["pending"]
        if pend is not None and t + 1e-9 >= pend[0]:
            state["pending"] = None
            upd = pend[1]
            ok = offer(ctrl, upd, stats)
            log.append({"t": round(t, 3), "offer": upd.seq, "applied": ok, "reason": stats.last_reason if not ok else ""})

    def post_hook(ctrl: Any, obs: Any, out: Any, t: float) -> None:
        req = watch.update(ctrl, obs.base_linear_velocity, out, t)
        if req is None:
            return
        entry: dict[str, Any] = {"t": round(t, 3), "plan_t": round(req.t, 3), "msg": request_message(req)}
        log.append(entry)
        if verbose:
            print(f"[{t:.3f}] {entry['msg']}", file=sys.stderr)
        tau = req.t + delay
        try:
            new = recovery_update(state["plan"], tau, req.displacement, robot, kinematics=kin)
        except PlanningError as err:
            entry["planning_error"] = str(err)
            return
        except Exception as err:  # noqa: BLE001
            entry["planning_error"] = f"{type(err).__name__}: {err}"
            return
        ts = float(new.summary["splice_time_s"])
        entry["splice_t"] = ts
        entry["footstep"] = [round(float(v), 4) if not isinstance(v, str) else v for v in new.summary["recovery_footstep"]]
        if ts < tau + RECOVERY_MARGIN:
            entry["late"] = True
            return
        state["seq"] += 1
        try:
            upd = prepare_update(ctrl, ReferenceTrajectory.from_plan(new, robot, kin), ts, seq=state["seq"])
        except SpliceRefused as err:
            entry["refused"] = str(err)
            return
        state["plan"] = new
        state["pending"] = (t + delay, upd)

    res = closed_loop.run({}, kw, pushes=[push] if push else [], plan=plan, tick_hook=tick_hook, post_hook=post_hook,
                          tail=tail)
    out = {k: v for k, v in res.items() if not k.startswith("_")}
    out["events"] = log
    out["splices_applied"] = stats.applied
    final_plan = state["plan"]
    out["goal"] = [round(float(v), 4) for v in np.asarray(final_plan.trunk_pos[-1, :2])]
    out["_commands"] = res["_commands"]
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--push", default="", help="TIME:FX,FY (sim time, N, base_link axes = odom on a straight walk)")
    ap.add_argument("--off", action="store_true", help="step_adjustment false")
    ap.add_argument("--delay", type=float, default=DELAY)
    ns = ap.parse_args(argv[1:])
    push = None
    if ns.push:
        tt, _, f = ns.push.partition(":")
        fx, fy = (float(v) for v in f.split(","))
        push = (float(tt), fx, fy)
    res = run(push, ns.steps, not ns.off, ns.delay, verbose=True)
    print(json.dumps({k: v for k, v in res.items() if not k.startswith("_")}))
    return 0 if res["fell_at"] is None else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
