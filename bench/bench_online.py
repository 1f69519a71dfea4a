"""Online walking benchmark (issue #14 receding horizon), in process (no ROS, no transport).

* ``online.continue_plan_ms_p50`` / ``_p99``: the planner's work per plan update --
  :func:`heeltoe_planner.continuation.continue_plan` (3 whole-body passes) of the table 7.1 plan
  at each of its step boundaries with a velocity command (0.4 m/s, 0.1 rad/s; 3 steps ahead, then
  rest).  The node's command-to-publish latency adds the message conversion and the wait for
  the worker (its ``replan_ms_p50/_p99`` diagnostics); this is the planning part only.
* ``online.plan_messages_serialized_ms_p50`` / ``_p99``: each of those updates' four messages
  built as rclpy objects and serialized (what the planner node did before) and
  ``online.plan_payloads_ms_p50`` / ``_p99``: the same messages' CDR bytes from the arrays
  (:func:`heeltoe_planner.plan_topics.plan_payloads`, what it publishes now).
* ``online.splice_jump_rad.<case>``: the largest tick-to-tick change of any commanded joint
  position within [-0.1, +0.3] s of the splice, walking the table 7.1 plan on PyBullet
  (heeltoe_walk.episode.in_process_walk) and splicing in, at DS_2, a continuation with step_length 0.45 m
  (``shorter``) or a turn (v_x 0.3 m/s, ω_z 0.3 rad/s: ``turn``); ``online.fixed_plan_max_step_rad``:
  the fixed plan's own largest sample-to-sample change (the acceptance bound);
  ``online.<case>.fell`` (0/1) and ``online.<case>.zmp_rms_{x,y}_mm``.

**Through the nodes** (:func:`node_walks`): the issue's long walks, each one ``walk.py``
subprocess (the three node processes, lockstep, headless, recorded; each its own ROS domain,
two at a time), the path figures from the recorded odom (:mod:`heeltoe_walk.path_tracking`):

* ``turn``: ω_z = 0.2 rad/s from t = 3 s to 16 s (the schedule that turns ~90°; yaw per step
  is limited to max_step_yaw / 2 = 0.2 rad) -> ``online.turn_heading_error_deg`` (vs π/2);
* ``circle``: v_x = ω_z = 0.2 (radius 1 m commanded) from 3 s to 51 s ->
  ``online.circle_radius_error_m`` (Kåsa fit of the trunk path while walking, vs 1 m),
  ``online.circle.swept_deg``;
* ``sidestep``: v_y = 0.1 m/s from 3 s to 12 s -> ``online.sidestep_error_m`` (vs (0, 0.5));
* ``square``: ``--goal 2,0,0`` then at rest ``--goal-at`` (2, 2, π/2) at 11 s, (0, 2, π) at 30 s, (0, 0, -π/2) at 49 s
  -> ``online.square_error_m`` (final position vs the start), the corner errors;
* ``goal``: ``--goal 2,0,0``, at rest (t = 11 s) the pose 90° to the left (2, 0, π/2) ->
  ``online.goal_error_m`` / ``online.goal_heading_error_deg`` (the first goal: the pose at rest
  when the second is published), ``online.goal.final_*`` for the second.

Per walk ``online.<walk>.{ok,fell,zmp_rms_x_mm,zmp_rms_y_mm,zmp_inside_pct,final_pose,
max_cmd_step_rad,recording_gaps,wall_s}`` (ZMP figures over the whole walk: first WALKING to the end of the
recording); ``online.splice_jump_rad``: the largest tick-to-tick change of any joint command in
any of these walks, between consecutive recorded ticks (it bounds every splice's jump; vs ``online.fixed_plan_max_step_rad``);
``online.replan_ms_p50`` / ``_p99``: the planner's own diagnostics (command received -> plan
published, including the wait for the worker), median of the walks' p50 and largest p99.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(in_process: bool = True, nodes: bool = True) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if in_process:
        out.update(run_in_process())
    if nodes:
        out.update(node_walks())
    return out


def update_timings(plan: Any, robot: Any, kin: Any) -> dict[str, Any]:
    """The planner's work per update of ``plan`` (module docstring): ``continue_plan`` and the
    update's four messages, before (objects, serialized) and now (:func:`plan_payloads`)."""
    from rclpy.serialization import serialize_message

    from heeltoe_planner.continuation import continuation_footsteps, continue_plan, splice_times
    from heeltoe_planner.plan_topics import plan_messages, plan_payloads

    out: dict[str, Any] = {}
    times, objects_ms, payloads_ms = [], [], []
    for k, _ in splice_times(plan)[:-1]:
        tic = time.perf_counter()
        steps = continuation_footsteps(plan, k, plan.params, cmd=(0.4, 0.0, 0.1), n_steps=3, robot=robot)
        update = continue_plan(plan, k, steps, kinematics=kin)
        times.append(1e3 * (time.perf_counter() - tic))
        objects_ms.append(_ms(lambda u=update: [serialize_message(m) for m in plan_messages(u, 1, 2)]))
        payloads_ms.append(_ms(lambda u=update: plan_payloads(u, 1, 2)))
    out["online.continue_plan_ms_p50"] = round(float(np.percentile(times, 50)), 1)
    out["online.continue_plan_ms_p99"] = round(float(np.percentile(times, 99)), 1)
    # an update's four messages: rclpy objects + serialize_message (before) vs plan_payloads (now)
    for key, ms in (("plan_messages_serialized", objects_ms), ("plan_payloads", payloads_ms)):
        out[f"online.{key}_ms_p50"] = round(float(np.percentile(ms, 50)), 1)
        out[f"online.{key}_ms_p99"] = round(float(np.percentile(ms, 99)), 1)
    return out


def run_in_process() -> dict[str, Any]:
    from heeltoe_controller.reference import ReferenceTrajectory
    from heeltoe_controller.splice import SpliceStats, offer, prepare_update
    from heeltoe_model.kinematics import RobotKinematics
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.continuation import continuation_footsteps, continue_plan, splice_times
    from heeltoe_planner.plan import make_plan
    from heeltoe_walk.constants import SETTLE_S
    from heeltoe_walk.episode import in_process_walk

    robot = load_robot()
    kin = RobotKinematics(robot)
    plan = make_plan(WalkParams(), robot, kinematics=kin)
    out: dict[str, Any] = update_timings(plan, robot, kin)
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
            if not done and ctrl.state == "WALKING" and t >= SETTLE_S + t_s - 0.5 - 1e-9:
                done["ok"] = offer(ctrl, prepare_update(ctrl, ref, t_s, seq=1), stats)

        res = in_process_walk(plan, tick_hook=hook)
        c = res.commands
        step = np.max(np.abs(np.diff(c[:, 1:], axis=0)), axis=1)
        tt = c[1:, 0]
        t_abs = SETTLE_S + t_s
        near = (tt >= t_abs - 0.1) & (tt <= t_abs + 0.3)
        out[f"online.splice_jump_rad.{case}"] = round(float(step[near].max()), 4)
        out[f"online.{case}.applied"] = int(bool(done.get("ok")))
        out[f"online.{case}.fell"] = int(res.fell_at is not None)
        out[f"online.{case}.zmp_rms_x_mm"], out[f"online.{case}.zmp_rms_y_mm"] = res.figures["zmp_rms_mm"]
    return out


def _ms(fn: Any) -> float:
    tic = time.perf_counter()
    fn()
    return 1e3 * (time.perf_counter() - tic)


HALF_PI = math.pi / 2
# name -> (walk.py arguments, what the figures compare with)
NODE_WALKS: dict[str, list[str]] = {
    "turn": ["--cmd-vel", "3:0,0,0.2", "--cmd-vel", "16:0,0,0"],
    "circle": ["--cmd-vel", "3:0.2,0,0.2", "--cmd-vel", "51:0,0,0"],
    "sidestep": ["--cmd-vel", "3:0,0.1,0", "--cmd-vel", "12:0,0,0"],
    "square": ["--goal", "2,0,0", "--goal-at", f"11:2,2,{HALF_PI}", "--goal-at", f"30:0,2,{math.pi}",
               "--goal-at", f"49:0,0,{-HALF_PI}"],
    "goal": ["--goal", "2,0,0", "--goal-at", f"11:2,0,{HALF_PI}"],
}
CIRCLE_RADIUS = 1.0  # [m] v_x / ω_z of the circle walk
SIDESTEP_TARGET = (0.0, 0.5, 0.0)
TURN_TARGET = (0.0, 0.0, HALF_PI)


def _walk_subprocess(name: str, args: list[str], out_dir: Path) -> dict[str, Any]:
    """One walk.py run (its own ROS domain: walk.py reserves one); its summary's main walk."""
    cmd = [sys.executable, str(ROOT / "walk.py"), "--no-gif", "--quiet", "--timeout", "900", "--out", str(out_dir), *args]
    env = {k: v for k, v in os.environ.items() if k != "HEELTOE_DOMAIN_ID"}
    t0 = time.monotonic()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1200, cwd=ROOT)
    wall = time.monotonic() - t0
    try:
        summary = json.loads(((out_dir / "latest").resolve() / "summary.json").read_text())
        walk = summary["walks"]["heel_toe"]
    except (OSError, KeyError, ValueError) as err:
        return {"ok": False, "reason": f"no summary ({err}): {proc.stderr[-300:]}", "_wall": wall}
    walk["_wall"] = wall
    walk["_code"] = proc.returncode
    return walk


def _odom_path(bag: str) -> dict[str, Any]:
    """Trunk path (t, x, y, yaw), joint commands and the first WALKING time from a walk's bag."""
    from heeltoe_msgs_py import diagnostics as dg
    from heeltoe_msgs_py.contract import NODE_CONTROLLER
    from heeltoe_walk.metrics import load_walk_data

    d = load_walk_data(bag)
    q = d.base_quat
    yaw = np.arctan2(2.0 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]), 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2))
    t_walk = next((float(e["t"]) for e in d.diagnostics
                   if NODE_CONTROLLER in e["name"] and e["values"].get(dg.STATE) == "WALKING"), None)
    return {"data": d, "path": np.column_stack([d.odom_t, d.base_pos[:, 0], d.base_pos[:, 1], yaw]), "t_walk": t_walk}


def _whole_walk_metrics(d: Any, t_walk: float | None) -> dict[str, Any]:
    """ZMP figures over the whole online walk (every plan, the stops between walks): the metrics'
    window is the plan's duration from its start, which for an online walk is the last plan's."""
    from dataclasses import replace as dc_replace

    from heeltoe_walk.metrics import analyse_walk

    t0 = float(d.odom_t[0]) if t_walk is None else t_walk
    bare = dc_replace(d, plan_com_t=np.zeros(0), plan_traj_t=np.zeros(0), plan_zmp_t=np.zeros(0))
    a = analyse_walk(bare, {"walk_start_time": t0, "n_steps": 0, "start_time": 0.0,
                            "end_time": max(0.1, float(d.odom_t[-1]) - t0)})
    return a.metrics


def _pose_at(path: np.ndarray, t: float) -> list[float]:
    k = int(np.clip(np.searchsorted(path[:, 0], t), 0, len(path) - 1))
    return path[k, 1:].tolist()


def _at_rest(path: np.ndarray, t: float, window: float = 0.5, tol: float = 0.01) -> bool:
    a, b = np.array(_pose_at(path, t - window)), np.array(_pose_at(path, t))
    return bool(np.hypot(*(b[:2] - a[:2])) < tol)


def node_walks(names: tuple[str, ...] | None = None, workers: int = 2) -> dict[str, Any]:
    """The issue's long walks through the nodes (module docstring)."""
    import tempfile
    from concurrent.futures import ThreadPoolExecutor

    from heeltoe_walk.path_tracking import fit_circle, pose_error, swept_yaw

    names = tuple(NODE_WALKS) if names is None else names
    base = Path(tempfile.mkdtemp(prefix="heeltoe-bench-online-"))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {n: pool.submit(_walk_subprocess, n, NODE_WALKS[n], base / n) for n in names}
        walks = {n: f.result() for n, f in futures.items()}
    out: dict[str, Any] = {"online.node_walks_dir": str(base)}
    jumps: list[float] = []
    p50s: list[float] = []
    p99s: list[float] = []
    for n, w in walks.items():
        key = f"online.{n}"
        out[f"{key}.ok"] = int(bool(w.get("ok")))
        out[f"{key}.wall_s"] = round(float(w.get("_wall", 0.0)), 1)
        if not w.get("ok"):
            out[f"{key}.reason"] = str(w.get("reason", ""))[:300]
        bag = w.get("bag")
        if not bag or not Path(bag).exists():
            out[f"{key}.fell"] = int("fell" in str(w.get("reason", "")))
            continue
        try:
            rec = _odom_path(bag)
            m = _whole_walk_metrics(rec["data"], rec["t_walk"])
        except Exception as err:  # noqa: BLE001 - a failed analysis must not hide the other walks
            out[f"{key}.analysis_error"] = repr(err)[:300]
            continue
        path, d = rec["path"], rec["data"]
        out[f"{key}.fell"] = int(bool(m.get("fell")) or "fell" in str(w.get("reason", "")))
        out[f"{key}.zmp_rms_x_mm"] = round(float(m["zmp_rms_x_mm"]), 2)
        out[f"{key}.zmp_rms_y_mm"] = round(float(m["zmp_rms_y_mm"]), 2)
        out[f"{key}.zmp_inside_pct"] = round(100.0 * float(m["zmp_inside_fraction"]), 2)
        out[f"{key}.toe_off_max_deg"] = round(float(m.get("toe_off_max_deg") or 0.0), 2)
        out[f"{key}.heel_strike_max_deg"] = round(float(m.get("heel_strike_max_deg") or 0.0), 2)
        try:  # every walk of the session against its own plan (toe-off / heel strike vs plan)
            from heeltoe_walk.walk_segments import segment_metrics, summarise_segments

            ws = summarise_segments(segment_metrics(bag))
            out[f"{key}.walks"] = ws["walks"]
            pe = ws["foot_pitch_max_error_deg"]
            out[f"{key}.pitch_error_max_deg"] = None if pe is None else round(float(pe), 2)
            out[f"{key}.walk_zmp_inside_min_pct"] = (None if ws["zmp_inside_fraction"] is None
                                                     else round(100.0 * float(ws["zmp_inside_fraction"]), 2))
        except Exception as err:  # noqa: BLE001 - recorded, the other figures stand
            out[f"{key}.segments_error"] = repr(err)[:300]
        final = path[-1, 1:].tolist()
        out[f"{key}.final_pose"] = [round(v, 4) for v in final]
        if len(d.q_cmd) > 1:
            # tick to tick only: on a loaded machine the recorder loses commands (gaps of
            # hundreds of ms), and a change across a gap is no jump of the controller's
            dt = np.diff(d.cmd_t)
            tick = float(np.median(dt))
            consecutive = np.abs(dt - tick) <= 0.25 * tick
            step = float(np.max(np.abs(np.diff(d.q_cmd, axis=0))[consecutive]))
            out[f"{key}.max_cmd_step_rad"] = round(step, 4)
            out[f"{key}.recording_gaps"] = int((dt > 1.5 * tick).sum())
            jumps.append(step)
        pl = (w.get("online") or {}).get("planner") or {}
        for src, dst in (("replan_ms_p50", p50s), ("replan_ms_p99", p99s)):
            try:
                dst.append(float(pl[src]))
                out[f"{key}.{src}"] = float(pl[src])
            except (KeyError, TypeError, ValueError):
                pass
        if n == "turn":
            e_p, e_psi = pose_error(final, TURN_TARGET)
            out["online.turn_heading_error_deg"] = round(math.degrees(e_psi), 2)
            out["online.turn.position_drift_m"] = round(e_p, 4)
        elif n == "sidestep":
            e_p, e_psi = pose_error(final, SIDESTEP_TARGET)
            out["online.sidestep_error_m"] = round(e_p, 4)
            out["online.sidestep.heading_error_deg"] = round(math.degrees(e_psi), 2)
        elif n == "circle":
            t_w = rec["t_walk"] or float(path[0, 0])
            # the circle proper: from one step after the walk starts to the stop command
            sel = (path[:, 0] >= t_w + 1.0) & (path[:, 0] <= 51.0)
            cx, cy, r, rms = fit_circle(path[sel, 1:3])
            out["online.circle_radius_error_m"] = round(abs(r - CIRCLE_RADIUS), 4)
            out["online.circle.radius_m"] = round(r, 4)
            out["online.circle.centre"] = [round(cx, 4), round(cy, 4)]
            out["online.circle.fit_rms_m"] = round(rms, 4)
            out["online.circle.swept_deg"] = round(math.degrees(swept_yaw(path[:, 3])), 1)
        elif n in ("square", "goal"):
            times = [float(a[1]) for a in (w.get("online") or {}).get("goal_at", [])]
            args = NODE_WALKS[n]
            goals = [tuple(float(v) for v in args[i + 1].split(":")[-1].split(",")) for i, a in enumerate(args)
                     if a in ("--goal", "--goal-at")]
            # the pose when the next goal was published = the arrival at the previous goal, if
            # the robot was at rest then (trunk moved < 1 cm in the 0.5 s before); else None
            arrivals = [_pose_at(path, t) if _at_rest(path, t) else None for t in times] + [final]
            errs = [(math.nan, math.nan) if p is None else pose_error(p, g) for p, g in zip(arrivals, goals)]
            out[f"{key}.goal_errors_m"] = [None if math.isnan(e[0]) else round(e[0], 4) for e in errs]
            out[f"{key}.goal_heading_errors_deg"] = [None if math.isnan(e[1]) else round(math.degrees(e[1]), 2)
                                                     for e in errs]
            if n == "square":
                out["online.square_error_m"] = round(pose_error(final, (0.0, 0.0, 0.0))[0], 4)
            else:
                out["online.goal_error_m"] = round(errs[0][0], 4)
                out["online.goal_heading_error_deg"] = round(math.degrees(errs[0][1]), 2)
                out["online.goal.final_error_m"] = round(errs[-1][0], 4)
                out["online.goal.final_heading_error_deg"] = round(math.degrees(errs[-1][1]), 2)
    if jumps:
        out["online.splice_jump_rad"] = round(max(jumps), 4)
    if p50s:
        out["online.replan_ms_p50"] = round(float(np.median(p50s)), 1)
    if p99s:
        out["online.replan_ms_p99"] = round(max(p99s), 1)
    return out
