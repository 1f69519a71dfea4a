"""Leg IK and kinematics figures (thesis 6.4): time per leg solve for the three methods on the
same walking-like targets, sampling-database build time and raw accuracy, leg FK time.

All timings are measured side by side in one process; ratios against the analytic solver are
reported too ("ik.numerical_over_analytic").  Run alone with ``python bench/bench_ik.py``.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from typing import Any, cast

import numpy as np

from heeltoe_model.inverse_kinematics import (
    AnalyticLegIK,
    NumericalLegIK,
    SamplingLegIK,
    clear_memory_cache,
    walking_like_targets,
)
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot, stand_pose
from heeltoe_model.rotations import rotation_angle_between

N_TARGETS = 200  # per leg


def _per_call_us(fn: Callable[..., Any], calls: list[tuple], repeat: int = 1) -> np.ndarray:
    """Per-call wall times [µs] of fn(*args) for each args tuple (best of ``repeat`` passes)."""
    best = np.full(len(calls), np.inf)
    for _ in range(repeat):
        for i, args in enumerate(calls):
            t0 = time.perf_counter_ns()
            fn(*args)
            best[i] = min(best[i], (time.perf_counter_ns() - t0) * 1e-3)
    return best


def run() -> dict[str, float]:
    robot = load_robot()
    kin = RobotKinematics(robot)
    targets = {s: walking_like_targets(robot, s, N_TARGETS, seed=3) for s in ("l_", "r_")}
    calls = [(s, targets[s][0][i], targets[s][1][i]) for s in targets for i in range(N_TARGETS)]
    out: dict[str, float] = {}

    analytic = AnalyticLegIK(robot)
    numerical = NumericalLegIK(robot, kin)
    with tempfile.TemporaryDirectory() as cache:
        clear_memory_cache()
        t0 = time.perf_counter()
        sampling = SamplingLegIK(robot, cache_dir=cache)
        out["ik.sampling_build_s"] = time.perf_counter() - t0
        clear_memory_cache()
        t0 = time.perf_counter()
        SamplingLegIK(robot, cache_dir=cache)
        out["ik.sampling_cache_load_s"] = time.perf_counter() - t0
    out["ik.sampling_cells"] = float(sampling.n_cells)
    out["ik.sampling_samples"] = float(sampling.n_samples)

    ta = _per_call_us(analytic.solve, calls, repeat=5)
    tn = _per_call_us(numerical.solve, calls, repeat=1)
    ts = _per_call_us(sampling.solve, calls, repeat=3)
    out["ik.analytic_us"] = float(np.mean(ta))
    out["ik.analytic_p99_us"] = float(np.percentile(ta, 99))
    out["ik.numerical_us"] = float(np.mean(tn))
    out["ik.sampling_us"] = float(np.mean(ts))
    out["ik.numerical_over_analytic"] = out["ik.numerical_us"] / out["ik.analytic_us"]
    out["ik.sampling_over_analytic"] = out["ik.sampling_us"] / out["ik.analytic_us"]

    # vectorised, planner-sized: table 7.1 plan ~3000 samples per leg
    R3 = np.concatenate([targets["l_"][0]] * 15)
    p3 = np.concatenate([targets["l_"][1]] * 15)
    t0 = time.perf_counter()
    analytic.solve_many("l_", R3, p3)
    out["ik.analytic_many_3000_ms"] = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    sampling.solve_many("l_", R3, p3)
    out["ik.sampling_many_3000_ms"] = (time.perf_counter() - t0) * 1e3

    # accuracy (max over both legs) and restarts
    pos_err: dict[str, list[float]] = {"analytic": [], "numerical": [], "sampling": []}
    rot_err: dict[str, list[float]] = {"analytic": [], "numerical": [], "sampling": []}
    attempts = []
    for side, (R, p) in targets.items():
        for name, ik in (("analytic", analytic), ("numerical", numerical), ("sampling", sampling)):
            if name == "numerical":
                q: Any = []
                for i in range(len(p)):
                    q.append(ik.solve(side, R[i], p[i]))
                    attempts.append(numerical.last_attempts)
                q = np.array(q)
            else:
                q = ik.solve_many(side, R, p)
            Rf, pf = kin.leg_fk_many(side, q)
            pos_err[name].extend(np.linalg.norm(pf - p, axis=1))
            rot_err[name].extend(cast(np.ndarray, rotation_angle_between(Rf, R)))  # (N, 3, 3) in: (N,) out
    for name in pos_err:
        out[f"ik.{name}_pos_err_max_m"] = float(np.max(pos_err[name]))
        out[f"ik.{name}_rot_err_max_rad"] = float(np.max(rot_err[name]))
    out["ik.sampling_pos_err_median_m"] = float(np.median(pos_err["sampling"]))
    out["ik.sampling_rot_err_median_rad"] = float(np.median(rot_err["sampling"]))
    out["ik.numerical_attempts_max"] = float(max(attempts))

    # kinematics
    q6 = [analytic.solve(*c) for c in calls[:N_TARGETS]]
    tf = _per_call_us(kin.leg_fk, [("l_", q) for q in q6], repeat=5)
    out["kinematics.leg_fk_us"] = float(np.mean(tf))
    tp = _per_call_us(kin.leg_fk_pinocchio, [("l_", q) for q in q6], repeat=3)
    out["kinematics.leg_fk_pinocchio_us"] = float(np.mean(tp))
    tj = _per_call_us(kin.leg_jacobian, [("l_", q) for q in q6], repeat=3)
    out["kinematics.leg_jacobian_us"] = float(np.mean(tj))

    n = 3000
    t = np.arange(n) * 0.005
    q12 = np.tile(stand_pose(robot, 0.55), (n, 1)) + 0.1 * np.sin(np.outer(t, np.linspace(1, 3, 12)))
    pos = np.stack([0.3 * t, 0.02 * np.sin(t), 0.55 + 0.0 * t], axis=1)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    t0 = time.perf_counter()
    kin.whole_body_zmp(t, pos, quat, q12)
    out["kinematics.whole_body_zmp_3000_ms"] = (time.perf_counter() - t0) * 1e3
    return out


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key} = {value:.6g}")
