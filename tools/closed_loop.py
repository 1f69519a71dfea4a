#!/usr/bin/env python3
"""In-process closed loop: planner core -> controller core -> PyBullet backend, no ROS.

The same tick protocol as the lockstep nodes (observation t_k -> command -> step), for quick
experiments on the walk's physics and control (a 12-step walk takes ~15 s here instead of ~90 s
through the nodes).  It is an engineering tool, not the product: ``walk.py`` is what users run.

    .venv/bin/python tools/closed_loop.py --steps 4 --ctrl zmp_feedback=true --plan step_length=0.5

Prints ZMP tracking RMS per axis (walking ticks with a defined measured ZMP), the final trunk
error, the fall time if any and the joint tracking error.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from typing import Any

import numpy as np

from heeltoe_controller.controller import PreviewController
from heeltoe_controller.controller_config import DONE, FALLEN, IDLE, WALKING, ControllerConfig
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import WalkParams
from heeltoe_planner.plan import make_plan
from heeltoe_sim.backend import PyBulletBackend
from heeltoe_walk.constants import SETTLE_S  # walk.py's settle time, one source


def _value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _pairs(items: list[str]) -> dict[str, Any]:
    out = {}
    for it in items:
        k, _, v = it.partition("=")
        out[k] = _value(v)
    return out


def yaml_controller_config() -> ControllerConfig:
    """ControllerConfig with config/controller.yaml's values (as walk.py runs the node)."""
    from pathlib import Path

    import yaml

    from heeltoe_controller.node_parameters import NODE_APPROACH_TIME

    data = yaml.safe_load((Path(__file__).resolve().parents[1] / "config" / "controller.yaml").read_text())
    params = dict(data["heeltoe_controller"]["ros__parameters"])
    fields = set(ControllerConfig.__dataclass_fields__)
    kw: dict[str, Any] = {"approach_time": NODE_APPROACH_TIME}
    kw.update({k: v for k, v in params.items() if k in fields})
    for k, v in kw.items():
        if isinstance(v, int) and not isinstance(v, bool) and isinstance(getattr(ControllerConfig, k, 0.0), float):
            kw[k] = float(v)
    return ControllerConfig(**kw)


def run(plan_kw: dict[str, Any], ctrl_kw: dict[str, Any], sim_kw: dict[str, Any] | None = None,
        pushes: list[tuple[float, float, float]] | None = None, backend_hook: Any = None,
        plan: Any = None, tick_hook: Any = None, post_hook: Any = None, tail: float = 0.5) -> dict[str, Any]:
    """``plan``: walk this plan (e.g. a footstep plan of heeltoe_planner.turning) instead of
    make_plan(WalkParams(**plan_kw)); plan_kw then only sets the stand height.  ``tick_hook(ctrl,
    t)``: called before every tick (e.g. to splice a plan update in, heeltoe_controller.splice);
    ``post_hook(ctrl, obs, out, t)`` after it (its command is out; e.g. the step watch).
    ``_commands`` of the result: (ticks, 13) rows t, commanded joint positions (walking and done)."""
    robot = load_robot()
    params = replace(WalkParams(), **plan_kw) if plan is None else plan.params
    plan = make_plan(params, robot) if plan is None else plan
    ref = ReferenceTrajectory.from_plan(plan, robot)
    cfg = replace(yaml_controller_config(), **ctrl_kw)
    ctrl = PreviewController(robot, ref, cfg)
    backend = PyBulletBackend(robot, 1000.0, cfg.rate_hz, stand_height=params.trunk_height, **(sim_kw or {}))
    if backend_hook is not None:
        backend_hook(backend)
    obs = backend.reset()
    duration = float(plan.t[-1])
    t_end = SETTLE_S + duration + tail  # [s] sim time: the walk and this long after it
    rows: list[tuple[float, ...]] = []
    fell_at = None
    pushes = sorted(pushes or [])
    q_err = []
    trace: list[Any] = []
    cmds: list[np.ndarray] = []
    try:
        while obs.t < t_end:
            t = obs.t
            if ctrl.state == IDLE and t + 1e-9 >= SETTLE_S:
                ctrl.start(t)
            while pushes and t + 1e-9 >= pushes[0][0]:
                _, fx, fy = pushes.pop(0)
                backend.push([fx, fy, 0.0])
            if tick_hook is not None:
                tick_hook(ctrl, t)
            out = ctrl.update(obs, t)
            if post_hook is not None:
                post_hook(ctrl, obs, out, t)
            if ctrl.state == FALLEN:
                fell_at = t
                break
            if out.state == WALKING and out.zmp_measured is not None:
                rows.append((t, out.tick, *out.zmp_measured, *out.zmp_reference))
            if out.state == WALKING:
                trace.append((out.tick, obs, out))
            if out.state in (WALKING, DONE):
                cmds.append(np.concatenate([[t], out.command.position]))
            obs_next = backend.step(out.command)
            if ctrl.state in (WALKING, DONE):
                q_err.append(np.abs(obs_next.q - out.command.position))
            obs = obs_next
    finally:
        backend.close()
    a = np.array(rows) if rows else np.zeros((0, 6))
    err = a[:, 2:4] - a[:, 4:6]
    rms = np.sqrt(np.mean(err**2, axis=0)) if len(a) else np.array([math.nan, math.nan])
    final = np.asarray(obs.base_position)[:2] - np.asarray(plan.trunk_pos[-1, :2])
    qe = np.array(q_err) if q_err else np.zeros((1, 12))
    return {
        "fell_at": fell_at,
        "zmp_rms_mm": (1e3 * rms).round(1).tolist(),
        "zmp_p95_mm": (1e3 * np.percentile(np.abs(err), 95, axis=0)).round(1).tolist() if len(a) else None,
        "final_err_cm": round(100 * float(np.linalg.norm(final)), 2),
        "q_err_rms_mrad": round(1e3 * float(np.sqrt(np.mean(qe**2))), 2),
        "q_err_max_mrad": round(1e3 * float(qe.max()), 1),
        "ticks": len(a),
        "_rows": a,
        "_trace": trace,
        "_plan": plan,
        "_commands": np.array(cmds) if cmds else np.zeros((0, 13)),
    }


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--plan", nargs="*", default=[], help="WalkParams field=value")
    ap.add_argument("--ctrl", nargs="*", default=[], help="ControllerConfig field=value")
    ap.add_argument("--push", nargs="*", default=[], help="TIME:FX,FY (sim time, N)")
    ap.add_argument("--sim", nargs="*", default=[], help="heeltoe_sim.backend module constant=value (experiments)")
    ap.add_argument("--effort-scale", type=float, default=1.0, help="scale the sim's joint effort limits")
    ap.add_argument("--save", default="", help="write the per-tick ZMP rows (.npy)")
    ns = ap.parse_args(argv[1:])
    plan_kw = {"n_steps": ns.steps} | _pairs(ns.plan)
    pushes = []
    for s in ns.push:
        tt, _, f = s.partition(":")
        fx, fy = (float(v) for v in f.split(","))
        pushes.append((float(tt), fx, fy))
    import heeltoe_sim.backend as backend_module

    for k, v in _pairs(ns.sim).items():
        if not hasattr(backend_module, k):
            raise SystemExit(f"heeltoe_sim.backend has no constant {k}")
        setattr(backend_module, k, v)

    def hook(b: PyBulletBackend) -> None:
        if ns.effort_scale != 1.0:
            b._effort = [ns.effort_scale * f for f in b._effort]

    res = run(plan_kw, _pairs(ns.ctrl), pushes=pushes, backend_hook=hook)
    if ns.save:
        np.save(ns.save, res["_rows"])
    print(json.dumps({k: v for k, v in res.items() if not k.startswith("_")}))
    return 0 if res["fell_at"] is None else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
