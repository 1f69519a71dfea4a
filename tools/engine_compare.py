#!/usr/bin/env python3
"""Per-step comparison of the table 7.1 walk on PyBullet and MuJoCo, in process (no ROS).

Runs :func:`heeltoe_walk.episode.in_process_walk` (config/controller.yaml, ideal sensors) on each engine and prints,
per step (heel strike to heel strike), the ZMP tracking RMS, the largest trunk roll / pitch, the
largest sole pitch error against the plan, the estimator's position error at the step's end and
the largest ankle F_z; ``--svg PATH`` also writes the ZMP error and F_z over the first seconds of
the walk (docs/mujoco_vs_pybullet.svg).

    .venv/bin/python tools/engine_compare.py --steps 12 --svg docs/mujoco_vs_pybullet.svg
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from heeltoe_sim.engines import ENGINES, make_backend
from heeltoe_walk.arguments import parse_assignments
from heeltoe_walk.episode import EpisodeResult, in_process_walk, table_plan


def walk(engine: str, plan: Any, ctrl: dict[str, Any]) -> EpisodeResult:
    def backend(robot: Any, physics_rate_hz: float, control_rate_hz: float, **kw: Any) -> Any:
        return make_backend(engine, robot, physics_rate_hz=physics_rate_hz, control_rate_hz=control_rate_hz, **kw)

    return in_process_walk(plan, ctrl, backend_factory=backend)


def _rpy(q: np.ndarray) -> tuple[float, float]:
    x, y, z, w = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    return roll, pitch


def per_tick(res: EpisodeResult, plan: Any) -> np.ndarray:
    """Rows: plan tick, ZMP error x, y [m], trunk roll, pitch [rad], F_z l, r [N], sole pitch
    error l, r [rad], estimator error x, y, z [m] (NaN without an estimate)."""
    rows = []
    for k, obs, out in res.trace:
        i = min(k, len(plan.t) - 1)
        e = out.zmp_error if out.zmp_error is not None else (math.nan, math.nan)
        est = out.trunk_position_estimate
        de = (np.asarray(est) - obs.base_position) if est is not None else np.full(3, math.nan)
        rows.append((k, e[0], e[1], *_rpy(obs.base_orientation), obs.wrench_l.force[2], obs.wrench_r.force[2],
                     obs.sole_pose["l_"][3] - plan.sole["l_"][i][3], obs.sole_pose["r_"][3] - plan.sole["r_"][i][3], *de))
    return np.array(rows)


def step_table(plan: Any, a: np.ndarray) -> list[dict[str, Any]]:
    strikes = sorted(k for s in ("l_", "r_") for k in range(1, len(plan.t))
                     if plan.contact[s][k - 1] == 0 and plan.contact[s][k] != 0)
    bounds = [0, *strikes, 1 << 30]
    out = []
    for i in range(len(bounds) - 1):
        b = a[(a[:, 0] >= bounds[i]) & (a[:, 0] < bounds[i + 1])]
        if not len(b):
            continue
        out.append({
            "step": i,
            "zmp_rms_mm": [round(1e3 * float(np.sqrt(np.nanmean(b[:, c] ** 2))), 1) for c in (1, 2)],
            "trunk_roll_pitch_max_deg": [round(math.degrees(float(np.abs(b[:, c]).max())), 2) for c in (3, 4)],
            "sole_pitch_err_max_deg": round(math.degrees(float(np.abs(b[:, 7:9]).max())), 2),
            "fz_max_n": round(float(b[:, 5:7].max())),
            "estimator_err_end_mm": [round(1e3 * float(v), 1) for v in b[-1, 9:12]],
        })
    return out


def svg(path: str, runs: dict[str, np.ndarray], t_end: float = 5.0) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for name, a in runs.items():
        m = a[:, 0] * 0.005 <= t_end
        t = a[m, 0] * 0.005
        ax[0].plot(t, 1e3 * a[m, 1], lw=0.7, label=name)
        ax[1].plot(t, 1e3 * a[m, 2], lw=0.7)
        ax[2].plot(t, a[m, 5] + a[m, 6], lw=0.7)
    ax[0].set_ylabel("ZMP error x [mm]")
    ax[1].set_ylabel("ZMP error y [mm]")
    ax[2].set_ylabel("F_z left + right [N]")
    ax[2].set_xlabel("plan time [s] (heel strikes at 1.6, 2.6, 3.6, 4.6 s)")
    ax[0].legend(fontsize=8)
    for x in ax:
        x.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--engines", nargs="*", default=list(ENGINES))
    ap.add_argument("--ctrl", nargs="*", default=[], help="ControllerConfig field=value")
    ap.add_argument("--svg", default="")
    ns = ap.parse_args(argv[1:])
    ctrl = parse_assignments(ns.ctrl)
    plan = table_plan({"n_steps": ns.steps})
    runs = {}
    for engine in ns.engines:
        res = walk(engine, plan, ctrl)
        a = per_tick(res, plan)
        runs[engine] = a
        print(json.dumps({"engine": engine, **res.figures}))
        for row in step_table(plan, a):
            print("  ", json.dumps(row))
    if ns.svg:
        svg(ns.svg, runs)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
