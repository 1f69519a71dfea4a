"""A session of walk.py: the parameters from the command line (refused up front if a node does
not declare them), ``runs/<timestamp>/`` (and ``runs/latest``), the DDS domain, the main walk and
the comparison walks, then ``summary.json`` and the report (:func:`run_session`)."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from heeltoe_walk.arguments import parse_params
from heeltoe_walk.constants import NODES
from heeltoe_walk.parameters import load_profile, load_yaml_params, unknown_parameters
from heeltoe_walk.state import WalkResult


def session_parameters(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    """The overrides of ``--param``, ``--steps`` and ``--profile`` (an explicit --param wins)."""
    params = parse_params(args.param)
    if args.push and len(args.push) > 10:
        raise SystemExit("--push: at most 10 pushes (they are published up front on a depth-10 topic)")
    if args.steps is not None:
        params["planner"]["n_steps"] = args.steps
    if args.profile:
        for key, prof in load_profile(args.profile).items():  # explicit --param wins
            params[key] = {**prof, **params.get(key, {})}
    return params


def make_run_dir(out: Path) -> Path:
    """A new ``out/<timestamp>[-n]/``; ``out/latest`` points at it."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = (out / stamp).resolve()
    n = 1
    while run_dir.exists():
        run_dir = (out / f"{stamp}-{n}").resolve()
        n += 1
    run_dir.mkdir(parents=True)
    latest = out / "latest"
    try:
        if latest.is_symlink() or latest.exists():
            latest.unlink()
        latest.symlink_to(run_dir.name)
    except OSError:
        pass
    return run_dir


def open_domain() -> int:
    """The session's DDS domain (``HEELTOE_DOMAIN_ID`` claimed, else one reserved), kept on localhost."""
    from heeltoe_msgs_py.environment import apply_localhost_env, claim_domain_id, reserve_domain_id

    if os.environ.get("HEELTOE_DOMAIN_ID"):  # chosen by hand (or the test run's own): claimed, not reserved
        domain_id = int(os.environ["HEELTOE_DOMAIN_ID"])
        claim_domain_id(domain_id)
    else:
        domain_id = reserve_domain_id()
    apply_localhost_env(domain_id=domain_id)
    return domain_id


def comparison_variants(args: argparse.Namespace, params: dict[str, dict[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """The side-by-side walks: the other ZMP-feedback setting, the flat-foot baseline and the
    thesis' own model (config/thesis.yaml) -- {} when there are none (no recording, --no-compare,
    an online walk)."""
    if args.no_record or args.no_compare or args.goal is not None or args.cmd_vel or args.param_at or args.goal_at:
        return {}
    eff_ctrl = load_yaml_params(NODES["controller"][2], NODES["controller"][1])
    eff_ctrl.update(params.get("controller", {}))
    feedback = bool(eff_ctrl.get("zmp_feedback", True))
    variants = {
        ("zmp_feedback_on" if not feedback else "no_zmp_feedback"): {"controller": {"zmp_feedback": not feedback}},
        "flat_foot": {"planner": {"heel_toe": False}},
    }
    if args.profile != "thesis":
        variants["thesis_pure"] = load_profile("thesis")
    return variants


def run_walks(args: argparse.Namespace, domain_id: int, run_dir: Path, params: dict[str, dict[str, Any]],
              results: dict[str, WalkResult]) -> int:
    """The main walk, then the comparison walks, into ``results``; the exit code (0: the main walk
    succeeded, 130: interrupted -- every node stopped)."""
    from heeltoe_walk.ros.probe import GraphProbe
    from heeltoe_walk.ros.recorder import use_rclpy_decoder
    from heeltoe_walk.ros.run import run_walk

    use_rclpy_decoder()  # the metrics and the GIF read the bags with rclpy's (faster) deserialiser

    # Ctrl-C / SIGTERM: stop cleanly through the normal path (ProcessGroup.stop_all in finally)
    def _interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _interrupt)
    probe = GraphProbe("heeltoe_walk")
    record = not args.no_record
    code = 1
    try:
        main_res = run_walk(args, probe, domain_id, run_dir, "heel-toe", params, record)
        results["heel_toe"] = main_res
        for name, extra in comparison_variants(args, params).items():
            p2 = {k: dict(v) for k, v in params.items()}
            for k, v in extra.items():
                p2.setdefault(k, {}).update(v)
            results[name] = run_walk(args, probe, domain_id, run_dir / "compare" / name, name, p2, record)
        code = 0 if main_res.ok else 1
    except KeyboardInterrupt:
        print("\ninterrupted: every node stopped", file=sys.stderr)
        code = 130
    finally:
        probe.close()
    return code


def run_session(args: argparse.Namespace) -> int:
    """walk.py after its argument parsing: exit code 0 iff the main walk succeeded, 2 if a
    parameter is not declared (refused before anything starts), 130 on Ctrl-C / SIGTERM."""
    from heeltoe_walk.summary import MAIN_WALK, write_report_files, write_summary

    params = session_parameters(args)
    unknown = unknown_parameters(params)
    if unknown:  # refused before anything starts: one line, exit code 2
        print(unknown, file=sys.stderr)
        return 2
    run_dir = make_run_dir(args.out)
    domain_id = open_domain()
    results: dict[str, WalkResult] = {}
    code = run_walks(args, domain_id, run_dir, params, results)
    summary, metrics, analyses = write_summary(run_dir, domain_id, results)
    write_report_files(args, run_dir, results, summary, metrics, analyses)
    print(f"run: {run_dir}")
    if MAIN_WALK in results:
        res = results[MAIN_WALK]
        print(("walk succeeded: " if res.ok else "walk FAILED: ") + res.reason)
    return code
