#!/usr/bin/env python3
"""heeltoe walk: start the three nodes, walk the plan, record it, write the report (`make walk`).

Starts ``sim_node``, ``planner_node`` and ``controller_node`` as separate processes (plain
``subprocess``, the ``config/*.yaml`` parameter files, DDS kept on localhost in a domain of its
own), waits until they are ready (topics discovered, plan received, services up -- never a fixed
sleep), resets the sim to t = 0 once the sim steps in lockstep with the controller, lets the
controller start itself at exactly ``start_delay`` (SETTLE_S) of sim time (``autostart``; with
``--param controller.autostart:=false`` it calls ``/heeltoe_controller/start``), publishes the
``--push`` pushes up front (stamped with their sim time: the sim starts each at exactly that
tick), shows progress, and stops every node cleanly
(SIGINT, wait, then escalate; no orphan process, also on Ctrl-C or when one node dies -- then it
says which node died and why).  Each run leaves ``runs/<timestamp>/`` (and ``runs/latest``):
``summary.json``, ``report.html``, ``walk.gif`` and ``walk.mcap`` (every topic, ROS 2 CDR).

Exit code 0 if and only if the walk succeeded; otherwise one line says why.  A ``--param`` (or
a ``config/*.yaml`` key) that names a parameter the node does not declare is refused before
anything starts: one line naming the closest declared names, exit code 2.  ``summary.json``
records the parameters each node ran with, read back from the nodes once they are up.

Examples::

    python walk.py                                   # table 7.1 walk + the three comparison walks
    python walk.py --steps 4 --no-compare
    python walk.py --param planner.step_length:=0.4 --param controller.preview_time:=1.2
    python walk.py --push 5.5:60,0 --realtime
    python walk.py --steps 4 --lockstep-relay drop:obs@3.5,dup:cmd@4.0,delay:obs@4.5:0.3
    ip netns exec B python walk.py --node-prefix "sim=ip netns exec A"   # see the README, multi-host
    python walk.py --profile thesis --steps 4         # the thesis' own model (config/thesis.yaml)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

# walk.py's public names (tests and benches import them from heeltoe_walk; kept here for scripts)
from heeltoe_walk.arguments import (
    parse_cmd_vel,
    parse_garbage_at,
    parse_goal,
    parse_goal_at,
    parse_param_at,
    parse_params,
    parse_prefix,
    parse_push,
    parse_value,
)
from heeltoe_walk.constants import (
    ALIASES,
    CMD_VEL_END_S,
    CONFIG,
    FALL_LINGER_S,
    NODE_STOP_TIMEOUT_S,
    NODES,
    RECORD_MARGIN_S,
    RECORD_WAIT_TOPICS,
    SETTLE_S,
)
from heeltoe_walk.parameters import (
    declared_parameter_names,
    effective_parameters,
    load_profile,
    load_yaml_params,
    unknown_parameters,
    walk_length,
)

ROOT = Path(__file__).resolve().parent

__all__ = ["ALIASES", "CMD_VEL_END_S", "CONFIG", "FALL_LINGER_S", "NODES", "NODE_STOP_TIMEOUT_S", "RECORD_MARGIN_S",
           "RECORD_WAIT_TOPICS", "SETTLE_S", "build_parser", "declared_parameter_names", "effective_parameters",
           "load_profile", "load_yaml_params", "main", "parse_cmd_vel", "parse_garbage_at", "parse_goal", "parse_goal_at",
           "parse_param_at", "parse_params", "parse_prefix", "parse_push", "parse_value", "unknown_parameters", "walk_length"]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--param", action="append", default=[], metavar="NODE.NAME:=VALUE",
                    help="any node parameter, e.g. planner.step_length:=0.5 (repeatable)")
    ap.add_argument("--realtime", action="store_true", help="sim paced to the wall clock instead of lockstep")
    ap.add_argument("--gui", action="store_true", help="PyBullet GUI window (needs a display)")
    ap.add_argument("--no-record", action="store_true", help="no bag, no report (fastest)")
    ap.add_argument("--no-compare", action="store_true", help="skip the zmp_feedback:=false and flat-foot comparison walks")
    ap.add_argument("--push", action="append", type=parse_push, metavar="TIME:FX,FY",
                    help="push the trunk (base_link axes, FX, FY [N], for the sim's push_duration) from the first tick at or "
                         f"after sim time TIME [s] of the walk's episode (the walk starts at t = {SETTLE_S:g} s); "
                         "tick-exact (repeatable)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs", help="where runs/<timestamp>/ goes")
    ap.add_argument("--steps", type=int, default=None, help="number of steps (planner n_steps)")
    ap.add_argument("--profile", default=None, metavar="NAME",
                    help="parameter profile config/NAME.yaml on top of the node yamls (thesis: the thesis' model)")
    ap.add_argument("--goal", type=parse_goal, default=None, metavar="X,Y,YAW",
                    help="walk to this pose in odom [m, m, rad] (published on /goal_pose: turn towards it, walk, "
                         "turn to its heading, stop); no comparison walks")
    ap.add_argument("--cmd-vel", action="append", type=parse_cmd_vel, metavar="T:VX,VY,WZ",
                    help="from sim time T [s] of the episode (the robot stands until the first), publish this velocity "
                         "command on /cmd_vel (base_link: forward, sideways [m/s], yaw rate [rad/s]) until the next; "
                         "end with a zero command: the run ends when the robot has come to rest after the last "
                         "(repeatable; the planner plans online, no comparison walks)")
    ap.add_argument("--param-at", action="append", type=parse_param_at, metavar="T:NODE.NAME:=VALUE",
                    help="set a node parameter at sim time T [s] of the episode, while the robot walks (e.g. "
                         "4.5:planner.step_length:=0.45: the planner continues the walk with it from the next planned "
                         "step; repeatable; no comparison walks)")
    ap.add_argument("--goal-at", action="append", type=parse_goal_at, metavar="T:X,Y,YAW",
                    help="publish this goal pose on /goal_pose at sim time T [s] of the episode, while the robot walks "
                         "(it replaces the walk from the next planned step; repeatable; no comparison walks)")
    ap.add_argument("--garbage-at", action="append", type=parse_garbage_at, metavar="T",
                    help="publish a set of malformed /cmd_vel and /goal_pose messages (heeltoe_walk.bad_commands) at "
                         "sim time T [s] of the episode: the planner must drop and count every one (repeatable)")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit of one walk [s]")
    ap.add_argument("--ready-timeout", type=float, default=60.0, help="wall-clock limit for the nodes to get ready [s]")
    ap.add_argument("--no-gif", action="store_true", help="skip the GIF")
    ap.add_argument("--no-report", action="store_true",
                    help="record the bag and compute the metrics, but no GIF and no HTML report (faster)")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--lockstep-relay", metavar="SPEC", default="",
                    help="route /joint_states and /joint_commands through tools/lockstep_relay.py, which drops, "
                         "duplicates or delays the messages SPEC names (ACTION:WHICH@T[:DELAY],...; a test tool)")
    ap.add_argument("--node-prefix", action="append", type=parse_prefix, metavar="NODE=CMD",
                    help="start NODE (sim, planner, controller) under CMD, e.g. \"sim=ip netns exec A\" (repeatable)")
    return ap


def main(argv: list[str] | None = None) -> int:
    from heeltoe_walk.session import run_session

    return run_session(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
