"""Controller benchmark: gain synthesis, tick cost, bare preview step, ideal-world tracking.

Figures (all measured in this one run, so the ratios are meaningful):

* ``controller.gain_synthesis_ms``: DARE + K + G[1..320] for one axis (median of 20);
  ``controller.gain_synthesis_eigen_ms`` the thesis' eigenvector method, side by side.
* ``controller.tick_us_p50`` / ``_p99``: the whole ``PreviewController.update`` (validation,
  trunk estimate, leg FK, measured ZMP, preview step, analytic IK of both legs) on the table 7.1
  reference with the ideal three-mass world in the loop; ``controller.tick_p99_over_target`` =
  p99 / 500 µs; ``controller.tick_cpu_us_p50`` / ``_p99`` the same ticks' CPU time
  (``time.thread_time``: what the code costs, without the preemption of a shared machine, whose
  wall-clock p99 it otherwise measures).
* ``controller.preview_update_us``: the bare preview step (both axes) -- anchor 21 µs (numpy);
  ``controller.preview_update_over_anchor`` = measured / 21 µs.
* ``controller.ideal_rms_x_mm`` / ``_y_mm``: true ZMP tracking RMS with the ideal world, 1.6 s;
  ``controller.plan_mismatch_rms_x_mm`` / ``_y_mm`` the RMS of ε = p_ref - p_3m(plan) (what an
  uncorrected plan would show), and ``controller.ideal_rms_*_mm_without_touchdown_ticks`` the RMS
  without the 2 % largest-ε ticks (the single-tick spikes at swing-foot touch-down).
* ``controller.rms_mm_preview_<T>``: the horizon sweep T = 0.4 ... 2.0 s, RMS of |e| (both axes).
* ``controller.reference_is_synthetic``: 1 if the planner could not plan table 7.1 and the
  synthetic walk was used instead.
* Side by side with the baseline (issue #13 item 3: the tick before its optimisation, commit
  ``BASELINE_COMMIT``, extracted with ``git archive``): ``bench/tick_worker.py`` runs in
  ``SIDE_BY_SIDE_ROUNDS`` alternating pairs of processes (baseline tree, this tree), each timing
  the table 7.1 walk in the ideal world; the minima over the rounds (the least disturbed round:
  on the shared machine the same code's p50 varies by 2x from one minute to the next) are
  ``controller.side_by_side_tick_us_p50`` / ``_p99`` and ``..._cpu_us_p50`` / ``_p99`` (the bench's
  configuration above) and ``controller.side_by_side_walk_tick_us_p50`` / ``_p99`` (the default
  walk's aids and ``trunk_state_source = estimator``; the ideal world is no estimator's world, it
  falls after ~750 ticks, which are the ones timed), ``controller.estimator_us_in_process`` (p50
  of ``TrunkEstimator.last_us``) -- each also with the suffix ``_baseline``; and
  ``controller.load_average`` (1 min, at the start) and ``controller.side_by_side_note``. ``controller.estimator_us`` stays
  ``bench_realism``'s (PyBullet nominal cell).
"""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

TARGET_TICK_US = 500.0
ANCHOR_PREVIEW_US = 21.0
BASELINE_COMMIT = "48d9bf4"  # the controller core before the tick optimisation (issue #13 item 3)
SIDE_BY_SIDE_ROUNDS = 6
REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("heeltoe_msgs_py", "heeltoe_planner", "heeltoe_controller", "heeltoe_sim")


def _worker(src: Path) -> dict[str, float]:
    """bench/tick_worker.py in a fresh process on the packages under ``src``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(str(src / p) for p in PACKAGES))
    res = subprocess.run([sys.executable, str(REPO / "bench" / "tick_worker.py")], env=env, cwd=str(src.parent),
                         capture_output=True, text=True, check=False, timeout=900)
    if res.returncode != 0:
        raise RuntimeError(f"tick_worker.py on {src} failed ({res.returncode}): {res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def side_by_side(rounds: int = SIDE_BY_SIDE_ROUNDS) -> dict[str, Any]:
    """The tick of this tree and of BASELINE_COMMIT's, alternating processes (see the docstring)."""
    out: dict[str, Any] = {"controller.load_average": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory(prefix="heeltoe_tick_base_") as tmp:
        base = Path(tmp)
        arch = subprocess.run(["git", "-C", str(REPO), "archive", BASELINE_COMMIT, "src", "config"], capture_output=True,
                              check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=arch, check=True)
        runs: dict[str, list[dict[str, float]]] = {"_baseline": [], "": []}
        for r in range(rounds):  # ABBA: each tree first in every other pair (no order bias)
            order = (("_baseline", base / "src"), ("", REPO / "src"))
            for suffix, src in order if r % 2 == 0 else order[::-1]:
                runs[suffix].append(_worker(src))
    keys = {"bench_p50": "tick_us_p50", "bench_p99": "tick_us_p99", "bench_cpu_p50": "tick_cpu_us_p50",
            "bench_cpu_p99": "tick_cpu_us_p99", "walk_p50": "walk_tick_us_p50", "walk_p99": "walk_tick_us_p99",
            "walk_cpu_p50": "walk_tick_cpu_us_p50", "walk_cpu_p99": "walk_tick_cpu_us_p99"}
    for suffix, rs in runs.items():
        for k, name in keys.items():
            vals = [r[k] for r in rs if k in r]
            if vals:
                out[f"controller.side_by_side_{name}{suffix}"] = round(float(np.min(vals)), 1)
        est = [r["estimator_us_p50"] for r in rs if "estimator_us_p50" in r]
        if est:
            out[f"controller.estimator_us_in_process{suffix}"] = round(float(np.min(est)), 1)
    load_end = round(os.getloadavg()[0], 2)
    out["controller.side_by_side_note"] = (
        f"{BASELINE_COMMIT} (baseline) and this tree in {rounds} alternating process pairs (ABBA), the least "
        "disturbed round of each (minimum over the rounds: the machine's load changes by 2x within a minute); "
        f"1-min load average {out['controller.load_average']} at the start, {load_end} at the end "
        "(2 cores shared: the wall-clock p99 is mostly preemption, the cpu_us figures are thread_time)"
    )
    return out


def _reference(robot: Any, kin: Any) -> tuple[Any, float]:
    from heeltoe_controller.reference import ReferenceTrajectory, synthetic_walk
    from heeltoe_model.walk_params import PlanningError, WalkParams

    try:
        from heeltoe_planner.plan import make_plan

        plan = make_plan(WalkParams(), robot, whole_body=False, kinematics=kin)
        return ReferenceTrajectory.from_plan(plan, robot, kin), 0.0
    except (ImportError, PlanningError):
        return synthetic_walk(robot, kinematics=kin), 1.0


def run() -> dict[str, float]:
    from heeltoe_controller.controller import PreviewController
    from heeltoe_controller.controller_config import ControllerConfig
    from heeltoe_controller.ideal_model import IdealThreeMassWorld
    from heeltoe_controller.preview_control import PreviewLaw, gain_synthesis, output_row
    from heeltoe_model.kinematics import RobotKinematics
    from heeltoe_model.robot import load_robot
    from heeltoe_walk.ideal_episode import run_ideal_episode

    robot = load_robot()
    kin = RobotKinematics(robot)
    out: dict[str, float] = {}
    d = output_row(robot, 0.55)
    for method, key in (("dare", "controller.gain_synthesis_ms"), ("eigen", "controller.gain_synthesis_eigen_ms")):
        gain_synthesis(0.005, 320, d, 1.0, 1e-6, method=method)
        times = []
        for _ in range(20):
            t0 = time.perf_counter()
            gain_synthesis(0.005, 320, d, 1.0, 1e-6, method=method)
            times.append(time.perf_counter() - t0)
        out[key] = round(1e3 * float(np.median(times)), 3)

    # bare preview step
    law = PreviewLaw(gain_synthesis(0.005, 320, d, 1.0, 1e-6))
    window = np.random.default_rng(0).normal(size=(320, 2)) * 1e-4
    e = np.array([1e-3, -1e-3])
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        law.step(e, window)
    out["controller.preview_update_us"] = round(1e6 * (time.perf_counter() - t0) / n, 2)
    out["controller.preview_update_over_anchor"] = round(out["controller.preview_update_us"] / ANCHOR_PREVIEW_US, 3)

    ref, synthetic = _reference(robot, kin)
    out["controller.reference_is_synthetic"] = synthetic
    cfg = ControllerConfig(zmp_delay_ticks=1, plan_zmp_model="three_mass")  # the ideal world: three-mass ZMP, one tick late
    ctrl = PreviewController(robot, ref, cfg, kin)
    cpu_s: list[float] = []
    update = ctrl.update

    def timed_update(obs: Any, t: float) -> Any:  # the tick's CPU time (thread_time: no preemption)
        c0 = time.thread_time()
        res = update(obs, t)
        cpu_s.append(time.thread_time() - c0)
        return res

    ctrl.update = timed_update  # type: ignore[method-assign]
    gc.collect()
    log = run_ideal_episode(ctrl, IdealThreeMassWorld(robot, ref, cfg.dt))
    us = 1e6 * log.tick_s
    out["controller.tick_us_p50"] = round(float(np.percentile(us, 50)), 1)
    out["controller.tick_us_p99"] = round(float(np.percentile(us, 99)), 1)
    cpu_us = 1e6 * np.asarray(cpu_s)
    out["controller.tick_cpu_us_p50"] = round(float(np.percentile(cpu_us, 50)), 1)
    out["controller.tick_cpu_us_p99"] = round(float(np.percentile(cpu_us, 99)), 1)
    out["controller.tick_p99_over_target"] = round(out["controller.tick_us_p99"] / TARGET_TICK_US, 3)
    rms = log.rms_mm()
    out["controller.ideal_rms_x_mm"] = round(float(rms[0]), 3)
    out["controller.ideal_rms_y_mm"] = round(float(rms[1]), 3)
    assert ctrl.prepared.eps is not None and ctrl.prepared.grid is not None  # a prepared walk has both
    eps = ctrl.prepared.eps[: ctrl.prepared.grid.n_plan]
    eps_rms = 1e3 * np.sqrt(np.mean(eps * eps, axis=0))
    out["controller.plan_mismatch_rms_x_mm"] = round(float(eps_rms[0]), 3)
    out["controller.plan_mismatch_rms_y_mm"] = round(float(eps_rms[1]), 3)
    k = np.clip(np.round((log.t_zmp) / cfg.dt).astype(int), 0, eps.shape[0] - 1)
    spike = np.abs(eps[k]).max(axis=1)
    keep = spike <= np.percentile(spike, 98)
    err = log.true_error[keep]
    rms_clean = 1e3 * np.sqrt(np.mean(err * err, axis=0))
    out["controller.ideal_rms_x_mm_without_touchdown_ticks"] = round(float(rms_clean[0]), 3)
    out["controller.ideal_rms_y_mm_without_touchdown_ticks"] = round(float(rms_clean[1]), 3)
    for T in (0.4, 0.8, 1.2, 1.6, 2.0):
        c = PreviewController(robot, ref, cfg.with_changes(preview_time=T), kin)
        lg = run_ideal_episode(c, IdealThreeMassWorld(robot, ref, cfg.dt))
        e2 = np.sum(lg.true_error**2, axis=1)
        out[f"controller.rms_mm_preview_{T:.1f}"] = round(float(1e3 * np.sqrt(np.mean(e2))), 3)
    out.update(side_by_side())
    return out


if __name__ == "__main__":
    for k, v in (side_by_side() if "--side-by-side" in sys.argv else run()).items():
        print(f"{k} = {v}")
