"""Fingerprints of the planner's outputs (issue #13, item 4): the plans that the vectorised
planner must reproduce within 1e-9 of the per-sample code it replaced.

``scenarios()`` plans: table 7.1 without and with the whole-body correction (make_plan), a
turning walk from the stand pose (plan_footsteps, 3 whole-body passes) and two online updates
of the table 7.1 plan (continue_plan at DS_2 and DS_5, a turning velocity command).
``fingerprint(plan)`` keeps, per plan array, every ``ROW_STRIDE``-th sample in full precision
and, per column, the plain and a weighted sum over all samples.

Regenerate (only when a plan is meant to change): ``.venv/bin/python test/heeltoe_planner/plan_fingerprint.py``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

DATA = Path(__file__).with_name("data") / "plan_fingerprint.json"
ROW_STRIDE = 193
ARRAYS = (
    "t", "zmp", "zmp_interpolated", "trunk_pos", "trunk_vel", "trunk_acc", "trunk_quat", "q", "dq",
    "three_mass_zmp", "trunk_pos_three_mass", "whole_body_zmp", "three_mass_zmp_published",
)
PER_SIDE = ("sole", "sole_vel", "contact")
SUMMARY_SKIP = ("planning_time_ms", "timing_ms")


def plan_arrays(plan: Any) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name in ARRAYS:
        v = getattr(plan, name)
        if v is not None:
            out[name] = np.asarray(v, dtype=float).reshape(np.shape(v)[0], -1)
    for name in PER_SIDE:
        for side, v in getattr(plan, name).items():
            out[f"{name}.{side}"] = np.asarray(v, dtype=float).reshape(np.shape(v)[0], -1)
    return out


def weights(n: int) -> np.ndarray:
    return 1.0 + (np.arange(n) % 7) / 7.0


def fingerprint(plan: Any) -> dict[str, Any]:
    arrays = {}
    for name, a in plan_arrays(plan).items():
        arrays[name] = {
            "shape": list(a.shape),
            "rows": a[::ROW_STRIDE].tolist(),
            "sum": a.sum(axis=0).tolist(),
            "wsum": (weights(a.shape[0]) @ a).tolist(),
        }
    summary = {}
    for k, v in plan.summary.items():
        if k in SUMMARY_SKIP:
            continue
        if isinstance(v, bool | int | float | str):
            summary[k] = v
        elif isinstance(v, list | tuple):
            summary[k] = [float(x) for x in np.ravel(v)]
    return {"arrays": arrays, "summary": summary}


def scenarios() -> dict[str, Any]:
    """name -> Plan (built with the installed planner)."""
    from heeltoe_model.footstep import LEFT
    from heeltoe_model.kinematics import RobotKinematics
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.commands import velocity_footsteps
    from heeltoe_planner.continuation import continuation_footsteps, continue_plan
    from heeltoe_planner.plan import make_plan
    from heeltoe_planner.turning import plan_footsteps, stand_feet

    robot = load_robot()
    kin = RobotKinematics(robot)
    p = WalkParams()
    out: dict[str, Any] = {}
    out["table71_three_mass"] = make_plan(p, robot, kinematics=kin, whole_body=False)
    out["table71"] = base = make_plan(p, robot, kinematics=kin)
    p4 = WalkParams(n_steps=4)
    steps = velocity_footsteps(stand_feet(p4), LEFT, (0.3, 0.0, 0.3), p4, 4, then_rest=True, robot=robot)
    out["turning_whole_body"] = plan_footsteps(steps, p4, robot, kinematics=kin, whole_body_iterations=3)
    for k in (2, 5):
        steps = continuation_footsteps(base, k, p, cmd=(0.4, 0.0, 0.1), n_steps=3, robot=robot)
        out[f"continue_ds{k}"] = continue_plan(base, k, steps, kinematics=kin)
    return out


def tolerance(name: str, tol: float = 1e-9) -> float:
    """``tol`` for positions, angles and ZMPs; the discrete derivatives carry the rounding of the
    positions (~1e-11 after the whole-body correction's BVP) times 1/dt = 200 and 1/dt² = 4e4:
    velocities 10 ``tol``, accelerations (and the ZMP of eq. 2.3 that they enter) 100 ``tol``."""
    if "acc" in name or "three_mass_zmp_published" in name:
        return 100.0 * tol
    if "vel" in name or name == "dq" or "joint_speed" in name:
        return 10.0 * tol
    return tol


def compare_arrays(name: str, a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> str | None:
    """None if the arrays are equal within :func:`tolerance` (``name``), else the difference."""
    if a.shape != b.shape:
        return f"{name}: shape {a.shape} != {b.shape}"
    d = float(np.max(np.abs(a - b), initial=0.0))
    return None if d <= tolerance(name, tol) else f"{name}: differs by {d:.3g} (tolerance {tolerance(name, tol):.3g})"


def compare(ref: dict[str, Any], plan: Any, tol: float = 1e-9) -> list[str]:
    """Differences of ``plan`` from the stored fingerprint ``ref`` (empty: equal within
    :func:`tolerance`)."""
    errs: list[str] = []
    have = plan_arrays(plan)
    if set(have) != set(ref["arrays"]):
        errs.append(f"arrays {sorted(set(have) ^ set(ref['arrays']))} differ in presence")
    for name, r in ref["arrays"].items():
        if name not in have:
            continue
        a = have[name]
        if list(a.shape) != r["shape"]:
            errs.append(f"{name}: shape {a.shape} != {r['shape']}")
            continue
        err = compare_arrays(name, a[::ROW_STRIDE], np.asarray(r["rows"]).reshape(-1, a.shape[1]), tol)
        if err:
            errs.append(f"sampled rows of {err}")
        w = weights(a.shape[0])
        # all elements within tol move the sums by at most tol * sum(weights) (+ their rounding)
        bound = tolerance(name, tol) * float(np.sum(w)) + 1e-12 * float(np.max(np.abs(a)) + 1.0) * a.shape[0]
        for key, val in (("sum", a.sum(axis=0)), ("wsum", w @ a)):
            d = float(np.max(np.abs(val - np.asarray(r[key]))))
            if d > bound:
                errs.append(f"{name}: {key} differs by {d:.3g} (bound {bound:.3g})")
    for k, v in ref["summary"].items():
        got = plan.summary.get(k)
        if isinstance(v, str | bool):
            if got != v:
                errs.append(f"summary {k}: {got!r} != {v!r}")
        elif isinstance(v, list):
            d = np.inf if got is None else np.max(np.abs(np.ravel(np.asarray(got, dtype=float)) - np.asarray(v)), initial=0.0)
            if d > tolerance(k, tol):
                errs.append(f"summary {k}: {got} != {v}")
        elif got is None or abs(float(got) - float(v)) > tolerance(k, tol) * max(1.0, abs(float(v))):
            errs.append(f"summary {k}: {got} != {v}")
    return errs


def main() -> None:
    data = {name: fingerprint(plan) for name, plan in scenarios().items()}
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(json.dumps(data, separators=(",", ":")))
    print(f"wrote {DATA} ({DATA.stat().st_size / 1e3:.0f} kB)", file=sys.stderr)
    if len(sys.argv) > 1:  # full arrays too (for a development comparison outside the repo)
        np.savez(sys.argv[1], **{f"{n}/{k}": v for n, p in scenarios().items() for k, v in plan_arrays(p).items()})


if __name__ == "__main__":
    main()
