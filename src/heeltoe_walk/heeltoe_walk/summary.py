"""What a session of walks leaves: ``summary.json`` (each walk's outcome, parameters, metrics,
phases, online figures), ``report.html`` and ``walk.gif`` of the main walk."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from heeltoe_walk.constants import NODES, ROOT
from heeltoe_walk.state import WalkResult

MAIN_WALK = "heel_toe"  # summary.json's key of the main walk (the others are comparison walks)


def path_tracking(online: dict[str, Any], t_end: float) -> dict[str, Any]:
    """summary.json's path-tracking figures of an online walk: the final pose (odom) against the
    last goal (position [m], heading [deg]) and against the end of the integrated /cmd_vel
    schedule (from the origin; the walk starts ~1.5 s after the first command, so this is a
    comparison with the ideal, not a tracking error of the controller)."""
    from heeltoe_walk.path_tracking import integrate_cmd_vel, pose_error

    out: dict[str, Any] = {}
    final = online.get("final_pose")
    if not final:
        return out
    goals = ([online["goal"]] if online.get("goal") else []) + [list(g[2:5]) for g in online.get("goal_at") or []]
    if goals:
        e_p, e_psi = pose_error(final, goals[-1])
        out.update(goal=[round(v, 4) for v in goals[-1]], goal_error_m=round(e_p, 4),
                   goal_heading_error_deg=round(math.degrees(e_psi), 3))
    if online.get("cmd_vel"):
        end = integrate_cmd_vel(online["cmd_vel"], t_end=max(t_end, 0.0))[-1, 1:].tolist()
        e_p, e_psi = pose_error(final, end)
        out.update(commanded_final_pose=[round(v, 4) for v in end], commanded_error_m=round(e_p, 4),
                   commanded_heading_error_deg=round(math.degrees(e_psi), 3))
    return out


def versions() -> dict[str, str]:
    from importlib import metadata

    out = {"python": sys.version.split()[0]}
    for dist in ("ros-jazzy-rclpy", "numpy", "scipy", "pybullet", "pin", "heeltoe-msgs-py"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    try:
        import subprocess

        out["git"] = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
    except OSError:
        pass
    return out


def analyse(result: WalkResult) -> tuple[dict[str, Any], Any]:
    """Metrics of one recorded walk and its analysis (the report's plots and the GIF reuse it: the
    bag is read once); ``({}, None)`` if there is no bag."""
    if result.bag is None or not result.bag.exists():
        return {}, None
    from heeltoe_walk.metrics import analyse_walk

    analysis = analyse_walk(result.bag, result.effective.get("planner"))
    return analysis.metrics, analysis


def add_walk_segments(res: WalkResult) -> None:
    """An online walk: every walk of the session against its own plan (heeltoe_walk.walk_segments)."""
    if res.bag is None or not res.bag.exists():
        return
    try:
        from heeltoe_walk.walk_segments import segment_metrics, summarise_segments

        segs = segment_metrics(res.bag, res.effective.get("planner"))
        res.online["walks"] = summarise_segments(segs)
        res.online["walk_segments"] = [
            {"walk_start_s": sg["walk_start_s"], "plan_seq": sg["plan_seq"],
             **{k: sg["metrics"].get(k) for k in ("zmp_rms_x_mm", "zmp_rms_y_mm", "zmp_inside_fraction",
                                                   "foot_pitch_max_error_deg", "fell")}}
            for sg in segs]
    except Exception as err:  # noqa: BLE001 - recorded; the walk's outcome stands
        res.online["walks"] = {"error": repr(err)}


def walk_entry(res: WalkResult, metrics: dict[str, dict[str, Any]], analyses: dict[str, Any], name: str) -> dict[str, Any]:
    """summary.json's entry of one walk; analyses its bag into ``metrics[name]`` / ``analyses[name]``."""
    entry: dict[str, Any] = {"ok": res.ok, "reason": res.reason, "wall_s": round(res.wall_s, 3), "sim_s": round(res.sim_s, 4),
                             "parameters": res.actual, "overrides": res.params, "final_state": res.final_state,
                             "controller_diagnostics": res.controller_diag,
                             "exit_codes": res.exit_codes, "bag": str(res.bag) if res.bag else None}
    t_analysis = time.monotonic()
    try:
        metrics[name], analyses[name] = analyse(res)
    except Exception as err:  # noqa: BLE001 - a failed analysis must not hide the walk's outcome
        metrics[name] = {"error": repr(err)}
    res.phases["analyse_bag"] = round(time.monotonic() - t_analysis, 3)
    entry["phases_s"] = res.phases
    if res.actual_error or set(res.actual) != set(NODES):
        entry["parameters_error"] = res.actual_error or "the walk ended before the nodes' parameters were read back"
    entry["metrics"] = metrics[name]
    if res.online:
        entry["online"] = res.online
        add_walk_segments(res)
    return entry


def write_summary(run_dir: Path, domain_id: int,
                  results: dict[str, WalkResult]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """Analyse every walk and write ``run_dir/summary.json``; returns (summary, metrics, analyses)."""
    summary: dict[str, Any] = {"run_dir": str(run_dir), "domain_id": domain_id, "versions": versions(), "walks": {}}
    metrics: dict[str, dict[str, Any]] = {}
    analyses: dict[str, Any] = {}
    for name, res in results.items():
        summary["walks"][name] = walk_entry(res, metrics, analyses, name)
    if MAIN_WALK in results:
        main = results[MAIN_WALK]
        summary["ok"] = main.ok
        summary["reason"] = main.reason
        summary["metrics"] = metrics.get(MAIN_WALK, {})
        summary["real_time_factor"] = main.sim_s / main.wall_s if main.wall_s else None
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary, metrics, analyses


def write_report_files(args: argparse.Namespace, run_dir: Path, results: dict[str, WalkResult], summary: dict[str, Any],
                       metrics: dict[str, dict[str, Any]], analyses: dict[str, Any]) -> None:
    """The main walk's GIF and report.html (unless --no-record / --no-report / --no-gif)."""
    record = not args.no_record
    if not (record and not args.no_report and MAIN_WALK in results and (main_bag := results[MAIN_WALK].bag)
            and main_bag.exists()):
        return
    t_report = time.monotonic()
    try:
        if not args.no_gif:
            from heeltoe_walk.render import render_gif

            main_data = analyses[MAIN_WALK].data if analyses.get(MAIN_WALK) is not None else main_bag
            render_gif(main_data, run_dir / "walk.gif")
        from heeltoe_walk.report import write_report

        comps = {k: v for k, v in metrics.items() if k != MAIN_WALK} or None
        report = write_report(run_dir, metrics.get(MAIN_WALK, {}), comps, main_bag, summary,
                              analysis=analyses.get(MAIN_WALK), render=not args.no_gif)
        print(f"report: {report}")
        if not args.quiet:
            print(f"[report] GIF and report.html written in {time.monotonic() - t_report:.1f} s")
    except Exception as err:  # noqa: BLE001
        print(f"report failed: {err!r}", file=sys.stderr)
