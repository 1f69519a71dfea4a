"""Planner benchmark: planning time of the table 7.1 walk, the single-mass ZMP -> COM BVP, and
(when pydrake is installed) Drake's ZmpPlanner on the same reference.

``run() -> dict[str, float]``:

* ``planner.plan_ms``: median time of :func:`make_plan` for table 7.1 at 200 Hz (2701 samples,
  analytic IK for every sample, joint velocities; the kinematics model reused as the node
  does; without the whole-body correction) -- target <= 20 ms (issue #13);
  ``planner.plan_whole_body_ms`` the same with the whole-body correction (the default, 3
  passes) -- target <= 50 ms; ``planner.plan_cold_ms`` building the Pinocchio model too;
  ``planner.plan_ms_uncached`` / ``planner.plan_whole_body_ms_uncached`` with the transition
  solutions' cache cleared before every plan (a plan for a new step length).
  ``planner.continue_plan_ms_p50`` / ``_p99``: :func:`continue_plan` (3 whole-body passes) of
  the table 7.1 plan at every step boundary but the last, a (0.4 m/s, 0, 0.1 rad/s) command for
  3 steps (the online update while walking; its footsteps not timed).  ``_cpu_ms`` variants:
  the same in process CPU time (less sensitive to a loaded machine).
* ``..._baseline``: the same figures of the planner before issue #13's vectorisation (commit
  :data:`BASELINE_COMMIT`, exported with ``git archive`` and timed in a subprocess in this run,
  alternating with the current code, two rounds each, the median of the rounds); absent when
  git or that commit is unavailable (``planner.baseline_ran`` 0.0).
* ``planner.plan_ms_ik_<method>`` (analytic, numerical, sampling): the same as
  ``plan_whole_body_ms`` with each ``ik_method`` (median of 1 after a warm-up), and
  ``planner.ik_fk_error_max_mm_<method>``: the worst FK(q) miss of its sole targets.
* ``planner.zmp_to_com_ms``: median time of :func:`zmp_to_com` (single-mass BVP, rest
  conditions) on the table 7.1 reference ZMP.
* ``planner.zmp_error_mm``: max |cart-table ZMP of that COM - reference| [mm], the COM's
  acceleration taken from the same BVP solved on a 5x finer grid (an independent derivative;
  with the BVP's own discrete derivative the error is at rounding level, reported as
  ``planner.zmp_error_discrete_mm``).  The reference is ch. 3's ZMP plus the start/end rest
  correction (``planner.rest_correction_mm``).
* ``planner.whole_body_zmp_ms``: :meth:`RobotKinematics.whole_body_zmp` of the table 7.1 plan
  (2701 samples, the centroidal momentum of all samples at once), median of 5;
  ``planner.whole_body_zmp_ms_per_sample`` the same with ``per_sample=True`` (one Pinocchio
  centroidal-momentum call per sample, the path the batched one replaced) and
  ``planner.whole_body_zmp_batched_diff_m`` the largest difference of the two ZMPs [m];
  ``planner.whole_body_zmp_ms_reference_path`` the older per-sample Python loop (kept here),
  side by side; ``planner.whole_body_zmp_identical`` 1.0 if it and ``per_sample=True`` agree
  bit for bit.
* plan figures: ``planner.whole_body_zmp_error_rms_mm`` / ``_max_mm`` (the three-mass model's
  error on the URDF's real mass distribution), ``planner.transition_residual_m``,
  ``planner.min_zmp_margin_mm``, ``planner.theta_i_deg`` (used) and ``planner.theta_i_thesis_deg``
  (eq. 4.1 unlimited), ``planner.max_joint_speed_rad_s``.
* Drake (``pydrake.planning.ZmpPlanner``, LQR on the cart-table model, the same
  reference as a first-order-hold PiecewisePolynomial, COM sampled at the plan's times):
  ``planner.drake_zmp_planner_ms``, ``planner.vs_drake_ratio`` (Drake time / ours) and
  ``planner.drake_zmp_error_mm`` (its cart-table ZMP vs the reference); ``planner.drake_ran`` is
  1.0 if pydrake was importable and the comparison ran, else 0.0 (and the three are absent).
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from heeltoe_model.inverse_kinematics import make_ik
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import GRAVITY, load_robot
from heeltoe_model.walk_params import WalkParams
from heeltoe_planner.plan import Plan, make_plan
from heeltoe_planner.three_mass import zmp_to_com

BASELINE_COMMIT = "48d9bf4"  # the planner before issue #13 item 4 (per-sample whole-body ZMP, 6x6 LU)
ROOT = Path(__file__).resolve().parents[1]


def _median_ms(fn: Callable[[], Any], repeat: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(times)


def _drake(t: np.ndarray, zmp: np.ndarray, h: float, x0: np.ndarray, r_weight: float) -> tuple[float, float, float] | None:
    """(time [ms], max and RMS cart-table ZMP error [m]) of Drake's ZmpPlanner, or None without
    pydrake.  Drake solves the single-mass LIPM as an LQR on the cart-table model with the
    cost  ∫ (y - y_d)ᵀ Q_y (y - y_d) + uᵀ R u  (y = ZMP, u = COM acceleration); Q_y = I and
    R = ``r_weight`` I.  Its error is evaluated with its own nominal COM acceleration."""
    try:
        from pydrake.planning import ZmpPlanner  # drake >= 1.20 (was pydrake.systems.controllers)
        from pydrake.trajectories import PiecewisePolynomial
    except ImportError as err:
        print(f"  (Drake comparison skipped: {err})")
        return None
    import logging

    logging.getLogger("drake").setLevel(logging.ERROR)  # "does not end in a stationary condition"

    def once() -> ZmpPlanner:
        zmp_pp = PiecewisePolynomial.FirstOrderHold(t, zmp.T)
        planner = ZmpPlanner()
        planner.Plan(zmp_pp, x0, h, GRAVITY, np.eye(2), r_weight * np.eye(2))  # type: ignore[arg-type]  # drake stub: ndarray[float64[m, n]]
        # sampling the result is part of the job (our BVP returns samples)
        np.array([np.asarray(planner.get_nominal_com(float(tk))).ravel()[:2] for tk in t])
        return planner

    ms = _median_ms(once, 3)
    planner = once()
    com = np.array([np.asarray(planner.get_nominal_com(float(tk))).ravel()[:2] for tk in t])
    acc = np.array([np.asarray(planner.get_nominal_comdd(float(tk))).ravel()[:2] for tk in t])
    zmp_err = np.abs(com - h / GRAVITY * acc - zmp)
    return ms, float(np.max(zmp_err)), float(np.sqrt(np.mean(zmp_err**2)))


def _whole_body_zmp_per_sample(kin: Any, t: np.ndarray, pos: np.ndarray, quat: np.ndarray, qj: np.ndarray) -> np.ndarray:
    """The whole-body ZMP as :meth:`RobotKinematics.whole_body_zmp` computed it before it was
    vectorised (one quaternion -> matrix and two mat-vecs per sample in Python): the reference
    of ``planner.whole_body_zmp_ms_reference_path`` (bench only; the same result bit for bit)."""
    import pinocchio as pin

    from heeltoe_model.centroidal import zmp_from_momentum_rate
    from heeltoe_model.rotations import rotation_matrix_from_quat

    n = t.size
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    flip = np.cumprod(np.where(np.einsum("ij,ij->i", quat[1:], quat[:-1]) < 0.0, -1.0, 1.0))
    quat[1:] *= flip[:, None]
    dpos = np.gradient(pos, t, axis=0, edge_order=2)
    dquat = np.gradient(quat, t, axis=0, edge_order=2)
    dqj = np.gradient(qj, t, axis=0, edge_order=2)
    qv, qw = quat[:, :3], quat[:, 3:]
    dv, dw = dquat[:, :3], dquat[:, 3:]
    omega_odom = 2.0 * (qw * dv - dw * qv - np.cross(dv, qv))
    com = np.empty((n, 3))
    ang = np.empty((n, 3))
    model, data = kin.model, kin.data
    qfull = np.empty(model.nq)
    vfull = np.empty(model.nv)
    for k in range(n):
        qfull[:3] = pos[k]
        qfull[3:7] = quat[k]
        qfull[kin._q_index] = qj[k]
        Rt = rotation_matrix_from_quat(quat[k]).T
        vfull[:3] = Rt @ dpos[k]
        vfull[3:6] = Rt @ omega_odom[k]
        vfull[kin._v_index] = dqj[k]
        pin.computeCentroidalMomentum(model, data, qfull, vfull)
        com[k] = data.com[0]
        ang[k] = data.hg.angular
    ddc = np.gradient(np.gradient(com, t, axis=0, edge_order=2), t, axis=0, edge_order=2)
    dL = np.gradient(ang, t, axis=0, edge_order=2)
    return zmp_from_momentum_rate(kin.total_mass, com, ddc, dL)  # type: ignore[arg-type]


def _times(fn: Callable[[], Any], repeat: int) -> tuple[list[float], list[float]]:
    """Wall and CPU times [ms] of ``repeat`` calls after one warm-up."""
    fn()
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        wall.append(1e3 * (time.perf_counter() - t0))
        cpu.append(1e3 * (time.process_time() - c0))
    return wall, cpu


def plan_timings(repeat: int = 10) -> dict[str, float]:
    """``plan_ms``, ``plan_whole_body_ms``, ``continue_plan_ms_p50/_p99`` (and ``_cpu_ms``
    medians) of the importable planner; runs with the current code and, in a subprocess,
    with the baseline commit's (only APIs both have)."""
    from heeltoe_planner.continuation import continuation_footsteps, continue_plan, splice_times

    robot = load_robot()
    params = WalkParams()
    kin = RobotKinematics(robot)
    ik = make_ik("analytic", robot)
    out: dict[str, float] = {}
    for key, wb, k in (("plan_ms", False, repeat), ("plan_whole_body_ms", True, max(3, repeat // 2))):
        wall, cpu = _times(lambda wb=wb: make_plan(params, robot, kinematics=kin, ik=ik, whole_body=wb), k)  # type: ignore[misc]
        out[key] = statistics.median(wall)
        out[key.replace("_ms", "_cpu_ms")] = statistics.median(cpu)
    plan = make_plan(params, robot, kinematics=kin, ik=ik)
    cases = []
    for k_s, _ in splice_times(plan)[:-1]:
        cases.append((k_s, continuation_footsteps(plan, k_s, plan.params, cmd=(0.4, 0.0, 0.1), n_steps=3, robot=robot)))
    walls, cpus = [], []
    continue_plan(plan, cases[0][0], cases[0][1], kinematics=kin)  # warm-up
    for _ in range(2):
        for k_s, steps in cases:
            c0, t0 = time.process_time(), time.perf_counter()
            continue_plan(plan, k_s, steps, kinematics=kin)
            walls.append(1e3 * (time.perf_counter() - t0))
            cpus.append(1e3 * (time.process_time() - c0))
    out["continue_plan_ms_p50"] = float(np.percentile(walls, 50))
    out["continue_plan_ms_p99"] = float(np.percentile(walls, 99))
    out["continue_plan_cpu_ms_p50"] = float(np.percentile(cpus, 50))
    return out


def _baseline_timings(repeat: int) -> dict[str, float] | None:
    """:func:`plan_timings` of :data:`BASELINE_COMMIT`'s planner (subprocess), None if unavailable."""
    with tempfile.TemporaryDirectory() as tmp:
        try:
            archive = subprocess.run(
                ["git", "-C", str(ROOT), "archive", BASELINE_COMMIT, "src", "config"], capture_output=True, check=True, timeout=60
            ).stdout
            subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True, timeout=60)
        except (OSError, subprocess.SubprocessError) as err:
            print(f"  (baseline {BASELINE_COMMIT} skipped: {err})")
            return None
        pkgs = [str(Path(tmp) / "src" / p) for p in ("heeltoe_msgs_py", "heeltoe_planner")]
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(pkgs + [str(ROOT / "bench")]),
            "HEELTOE_ROBOT_CONFIG": str(Path(tmp) / "config" / "robot.yaml"),
        }
        code = (
            "import json, heeltoe_planner, bench_planner as b; "
            f"assert heeltoe_planner.__file__.startswith({tmp!r}), heeltoe_planner.__file__; "
            f"print(json.dumps(b.plan_timings({int(repeat)})))"
        )
        try:
            res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env, timeout=900)
        except subprocess.SubprocessError as err:
            tail = getattr(err, "stderr", "") or ""
            print(f"  (baseline {BASELINE_COMMIT} failed: {err}: {tail.strip().splitlines()[-1:]})")
            return None
        return json.loads(res.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def run() -> dict[str, float]:
    from heeltoe_planner.transition import clear_transition_cache

    robot = load_robot()
    params = WalkParams()
    kin = RobotKinematics(robot)
    ik = make_ik("analytic", robot)
    out: dict[str, float] = {}

    # the whole-body ZMP of the table 7.1 plan (2701 samples), vectorised vs per sample, side by side
    wb_plan = make_plan(params, robot, kinematics=kin, ik=ik, whole_body=False)
    wb_args = (wb_plan.t, wb_plan.trunk_pos, np.tile([0.0, 0.0, 0.0, 1.0], (wb_plan.t.size, 1)), wb_plan.q)
    out["planner.whole_body_zmp_ms"] = _median_ms(lambda: kin.whole_body_zmp(*wb_args), 5)
    out["planner.whole_body_zmp_ms_per_sample"] = _median_ms(lambda: kin.whole_body_zmp(*wb_args, per_sample=True), 5)
    out["planner.whole_body_zmp_ms_reference_path"] = _median_ms(lambda: _whole_body_zmp_per_sample(kin, *wb_args), 5)
    per_sample = kin.whole_body_zmp(*wb_args, per_sample=True)
    out["planner.whole_body_zmp_identical"] = float(np.array_equal(per_sample, _whole_body_zmp_per_sample(kin, *wb_args)))
    out["planner.whole_body_zmp_batched_diff_m"] = float(np.max(np.abs(kin.whole_body_zmp(*wb_args) - per_sample)))

    # the current planner and the baseline commit's, alternating, two rounds each (medians)
    rounds: dict[str, list[dict[str, float]]] = {"": [], "_baseline": []}
    for _ in range(2):
        base = _baseline_timings(10)
        if base is not None:
            rounds["_baseline"].append(base)
        rounds[""].append(plan_timings(10))
    for suffix, runs in rounds.items():
        for key in (runs[0] if runs else {}):
            out[f"planner.{key}{suffix}"] = statistics.median(r[key] for r in runs)
    out["planner.baseline_ran"] = 1.0 if rounds["_baseline"] else 0.0
    if rounds["_baseline"]:
        for key in ("plan_ms", "plan_whole_body_ms", "continue_plan_ms_p50"):
            out[f"planner.{key}_speedup"] = out[f"planner.{key}_baseline"] / out[f"planner.{key}"]

    def uncached(wb: bool) -> Plan:
        clear_transition_cache()
        return make_plan(params, robot, kinematics=kin, ik=ik, whole_body=wb)

    out["planner.plan_ms_uncached"] = _median_ms(lambda: uncached(False), 10)
    out["planner.plan_whole_body_ms_uncached"] = _median_ms(lambda: uncached(True), 5)
    out["planner.plan_cold_ms"] = _median_ms(lambda: make_plan(params, robot, whole_body=False), 3)
    # each ik_method side by side: table 7.1 with the whole-body correction, as the node plans it
    # (sampling: the database answer refined numerically; its database is built/loaded first)
    for method in ("analytic", "numerical", "sampling"):
        solver = make_ik(method, robot)
        p_m = make_plan(params.with_changes(ik_method=method), robot, kinematics=kin, ik=solver)
        out[f"planner.plan_ms_ik_{method}"] = _median_ms(
            lambda: make_plan(params.with_changes(ik_method=method), robot, kinematics=kin, ik=solver), 1  # noqa: B023
        )
        out[f"planner.ik_fk_error_max_mm_{method}"] = 1e3 * p_m.summary["ik_fk_position_error_max_m"]

    plan = make_plan(params, robot, kinematics=kin, ik=ik)
    s = plan.summary
    out["planner.samples"] = float(s["samples"])
    out["planner.whole_body_zmp_error_rms_mm"] = 1e3 * s["whole_body_zmp_error_rms_m"]
    out["planner.whole_body_zmp_error_max_mm"] = 1e3 * s["whole_body_zmp_error_max_m"]
    out["planner.transition_residual_m"] = s["max_transition_residual_m"]
    out["planner.min_zmp_margin_mm"] = 1e3 * s["min_zmp_margin_m"]
    out["planner.three_mass_zmp_error_max_mm"] = 1e3 * s["three_mass_zmp_error_max_m"]
    out["planner.max_joint_speed_rad_s"] = s["max_joint_speed_rad_s"]
    assert plan.transition is not None
    out["planner.theta_i_deg"] = math.degrees(plan.transition.theta_i)
    out["planner.theta_i_thesis_deg"] = math.degrees(s["theta_i_thesis_rad"])

    # single-mass BVP on ch. 3's reference
    t, ref, h = plan.t, plan.zmp_interpolated, params.trunk_height
    start, end = (0.0, 0.0), (float(plan.trunk_pos[-1, 0]), 0.0)
    kw = {"start_time": params.start_time, "end_time": params.end_time}
    out["planner.zmp_to_com_ms"] = _median_ms(lambda: zmp_to_com(t, ref, h, start, end, **kw), 20)
    com = zmp_to_com(t, ref, h, start, end, **kw)
    cart = com.pos[:, :2] - h / GRAVITY * com.acc[:, :2]
    out["planner.zmp_error_discrete_mm"] = 1e3 * float(np.max(np.abs(cart - com.zmp)))
    tf = plan.gait.sample_times(params.sample_time / 5)
    fine = zmp_to_com(tf, np.asarray(plan.zmp_traj.evaluate(tf)), h, start, end, **kw)
    common = np.searchsorted(tf, t - 1e-12)
    cart_fine = com.pos[:, :2] - h / GRAVITY * fine.acc[common, :2]
    out["planner.zmp_error_mm"] = 1e3 * float(np.max(np.abs(cart_fine - com.zmp)[1:-1]))
    out["planner.rest_correction_mm"] = 1e3 * float(np.max(np.abs(com.correction)))

    # Drake, same reference, trunk height and sample times, starting at rest on the first ZMP
    # sample; R = 1e-6 (our jerk_weight's order) tracks best; R = 0.1 is Drake's default
    x0 = np.array([ref[0, 0], ref[0, 1], 0.0, 0.0])
    drake = _drake(t, ref, h, x0, 1e-6)
    out["planner.drake_ran"] = 0.0 if drake is None else 1.0
    if drake is not None:
        out["planner.drake_zmp_planner_ms"] = drake[0]
        out["planner.vs_drake_ratio"] = drake[0] / out["planner.zmp_to_com_ms"]
        out["planner.drake_zmp_error_mm"] = 1e3 * drake[1]
        out["planner.drake_zmp_error_rms_mm"] = 1e3 * drake[2]
        default = _drake(t, ref, h, x0, 0.1)
        assert default is not None
        out["planner.drake_default_weights_zmp_error_mm"] = 1e3 * default[1]
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=1))
