#!/usr/bin/env python3
"""In-process closed loop: planner core -> controller core -> PyBullet backend, no ROS.

The command line of :func:`heeltoe_walk.episode.in_process_walk` (the lockstep nodes' tick
protocol in one process, for quick experiments on the walk's physics and control).  It is an
engineering tool, not the product: ``walk.py`` is what users run.

    .venv/bin/python tools/closed_loop.py --steps 4 --ctrl zmp_feedback=true --plan step_length=0.5

Prints ZMP tracking RMS per axis (walking ticks with a defined measured ZMP), the final trunk
error, the fall time if any and the joint tracking error.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from heeltoe_walk.arguments import parse_assignments, parse_push
from heeltoe_walk.episode import in_process_walk, pybullet_backend, table_plan


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--plan", nargs="*", default=[], help="WalkParams field=value")
    ap.add_argument("--ctrl", nargs="*", default=[], help="ControllerConfig field=value")
    ap.add_argument("--push", nargs="*", default=[], help="TIME:FX,FY (sim time, N)")
    ap.add_argument("--sim", nargs="*", default=[], help="heeltoe_sim.backend.StepOptions field=value (experiments)")
    ap.add_argument("--effort-scale", type=float, default=1.0, help="scale the sim's joint effort limits")
    ap.add_argument("--save", default="", help="write the per-tick ZMP rows (.npy)")
    ns = ap.parse_args(argv[1:])
    pushes = [parse_push(s) for s in ns.push]
    from dataclasses import fields, replace

    from heeltoe_sim.backend import StepOptions

    sim_kw = parse_assignments(ns.sim)
    unknown = sorted(set(sim_kw) - {f.name for f in fields(StepOptions)})
    if unknown:
        raise SystemExit(f"--sim {unknown}: StepOptions has no such field ({[f.name for f in fields(StepOptions)]})")
    options = replace(StepOptions(), **sim_kw)

    def backend(robot: Any, physics_rate_hz: float, control_rate_hz: float, **kw: Any) -> Any:
        b = pybullet_backend(robot, physics_rate_hz, control_rate_hz, step_options=options, **kw)
        if ns.effort_scale != 1.0:
            b._effort = [ns.effort_scale * f for f in b._effort]  # type: ignore[attr-defined]
        return b

    plan = table_plan({"n_steps": ns.steps} | parse_assignments(ns.plan))
    res = in_process_walk(plan, parse_assignments(ns.ctrl), pushes=pushes, backend_factory=backend)
    if ns.save:
        np.save(ns.save, res.rows)
    print(json.dumps(res.figures))
    return 0 if res.fell_at is None else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
