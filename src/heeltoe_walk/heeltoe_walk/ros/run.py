"""One walk through the three nodes, in phases (:func:`run_walk`):

1. :func:`start_nodes` -- the recorder, the (optional) lockstep relay, the sim, planner and
   controller processes with their yaml and the overrides;
2. :func:`.readiness.wait_ready` and :func:`.readiness.read_parameters` -- endpoints discovered,
   the plan held by the controller (never a fixed sleep), the parameters read back;
3. :func:`.readiness.reset_episode` -- the sim reset to t = 0 once it steps in lockstep;
4. :func:`.events.prepare_inputs` -- pushes up front, the input publishers, /start without autostart;
5. :func:`walk_loop` -- progress, the scheduled inputs, until DONE (the recording then covers the
   plan's end), FALLEN or the time-out;
6. :func:`.finish.stop_and_collect` -- every node stopped (SIGINT, wait, escalate), the bag closed;
7. :func:`.finish.collect_result` -- the online summary and the nodes' exit codes -> :class:`WalkResult`.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from heeltoe_msgs_py import contract as c
from heeltoe_msgs_py import diagnostics as dg
from heeltoe_walk.constants import (
    CMD_VEL_END_S,
    FALL_LINGER_S,
    NODES,
    RECORD_MARGIN_S,
    RECORD_WAIT_TOPICS,
    ROOT,
)
from heeltoe_walk.parameters import effective_parameters, walk_length
from heeltoe_walk.progress import Progress
from heeltoe_walk.ros.events import prepare_inputs, publish_due
from heeltoe_walk.ros.finish import collect_result, stop_and_collect
from heeltoe_walk.ros.readiness import read_parameters, reset_episode, wait_ready
from heeltoe_walk.ros.walk import Walk
from heeltoe_walk.state import WalkFailed, WalkResult, time_resets


def start_nodes(w: Walk) -> None:
    """The recorder, the lockstep relay (``--lockstep-relay``) and the three node processes."""
    if w.record:
        from heeltoe_walk.ros.recorder import Recorder

        assert w.bag_path is not None  # set whenever record is
        w.recorder = Recorder(w.probe.node, w.bag_path)
        w.recorder.start()
    relay_args: list[str] = []
    if w.args.lockstep_relay:
        # a misbehaving link between sim and controller (tools/lockstep_relay.py): the
        # controller's lockstep topics are remapped onto the relay's
        from heeltoe_walk.processes import NodeProcess

        relay_args = ["-r", f"{c.TOPIC_JOINT_STATES.name}:=/relay{c.TOPIC_JOINT_STATES.name}",
                      "-r", f"{c.TOPIC_JOINT_COMMANDS.name}:=/relay{c.TOPIC_JOINT_COMMANDS.name}"]
        relay = NodeProcess("lockstep_relay", [sys.executable, str(ROOT / "tools" / "lockstep_relay.py"),
                                               "--impair", w.args.lockstep_relay], dict(w.group.env), w.group.log_dir)
        w.group.procs.append(relay.start())
    prefixes = dict(w.args.node_prefix or [])
    for key in ("sim", "planner", "controller"):
        exe, node_name, yaml_path = NODES[key]
        w.group.start(exe, name=node_name, params=w.params.get(key, {}), params_files=[yaml_path],
                      extra_args=relay_args if key == "controller" else (), prefix=prefixes.get(key, "").split())
    w.phase("start_processes")
    w.progress = Progress(w.label, w.duration, w.n_steps, float(w.pl.get("start_time", 0.7)),
                          float(w.pl.get("step_time", 1.0)), w.args.quiet)


def poll(w: Walk) -> float | None:
    """Take the newest sim time and diagnostics (the controller's of the new episode only), drop
    what the loop has read; returns the current ZMP error [mm] (None before both ZMPs arrived)."""
    if w.clock.last is not None:
        w.sim_t = w.clock.last.clock.sec + 1e-9 * w.clock.last.clock.nanosec
    online = w.cmd_vels or w.param_log or w.param_ats or w.goal_ats or w.goal_log
    for m in reversed(w.diag.messages[-10:]):
        if online and (pv := dg.diag_values(m, c.NODE_PLANNER)):
            w.planner_vals = pv
    for m in reversed(w.diag.messages[-10:]):
        v = dg.diag_values(m, c.NODE_CONTROLLER)
        if v and time_resets(v) > w.resets_before:  # not a late one of the old episode (autostart may have walked it)
            w.ctrl_vals = v
            break
    if w.fell_t is None and dg.state_of(w.ctrl_vals) == "FALLEN":  # when: the first FALLEN status's stamp (sim time)
        for m in w.diag.messages[-10:]:
            v = dg.diag_values(m, c.NODE_CONTROLLER)
            if v and time_resets(v) > w.resets_before and dg.state_of(v) == "FALLEN":
                w.fell_t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                break
    w.diag.messages[:-10] = []
    w.state = dg.state_of(w.ctrl_vals)
    zmp_err = None
    if w.zmp_meas.last is not None and w.zmp_ref.last is not None:
        a, b = w.zmp_meas.last.point, w.zmp_ref.last.point
        zmp_err = 1000.0 * math.hypot(a.x - b.x, a.y - b.y)
    for col in (w.zmp_meas, w.zmp_ref, w.clock, w.commands):
        col.messages[:-2] = []
    return zmp_err


def finish_recording(w: Walk) -> None:
    """The walk is DONE: the recording must cover the whole walk.  On a loaded machine our executor
    lags the sim by tens of ms, and what the sim sent but we had not received yet when its process
    stops is lost (seen: the last 70 ms, so the metrics' window varied); and every state stream
    the metrics read must reach that time in the recorder itself (its subscriptions are served
    after /clock's on a loaded machine)."""
    t_need = (w.t_walk0 + w.duration if not w.cmd_vels else w.sim_t) + RECORD_MARGIN_S
    deadline_rec = time.monotonic() + 10.0
    while w.record and w.sim_time() < t_need and time.monotonic() < deadline_rec:
        w.check_alive()
        time.sleep(0.02)
    need_ns = int(t_need * 1e9)
    while w.recorder is not None and time.monotonic() < deadline_rec and any(
        (w.recorder.newest_stamp_ns(tp) or -1) < need_ns for tp in RECORD_WAIT_TOPICS
    ):
        w.check_alive()
        time.sleep(0.02)


def fail_fallen(w: Walk) -> None:
    """FALLEN: keep the graph up a moment (the controller's held commands after the fall reach the
    bag and every subscriber before the nodes are stopped), then fail with the controller's reason."""
    linger = time.monotonic() + FALL_LINGER_S
    while time.monotonic() < linger:
        w.check_alive()
        time.sleep(0.02)
    why = w.ctrl_vals.get(dg.REASON, w.ctrl_vals.get(dg.MESSAGE, ""))
    t = w.fell_t if w.fell_t is not None else w.sim_t  # the controller's stamp; else when walk.py saw it
    raise WalkFailed(f"fell at t = {t - w.t_walk0:.2f} s into the walk ({why})")


def walk_loop(w: Walk) -> None:
    """Poll, publish what is due, show progress, until the walk is DONE (ok), FALLEN or times out."""
    deadline_wall = time.monotonic() + w.args.timeout
    started = time.monotonic()
    t_cmd_end = w.cmd_vels[-1][0] + CMD_VEL_END_S if w.cmd_vels else 0.0
    await_walk = False  # a --goal-at published at rest: its walk has not started yet
    while True:
        w.check_alive()
        zmp_err = poll(w)
        wall = time.monotonic() - started
        walk_t = max(0.0, w.sim_t - w.t_walk0)
        w.progress.update(walk_t, walk_t / wall if wall > 0 else 0.0, zmp_err, w.state)
        await_walk = publish_due(w, await_walk)
        if w.odom is not None:
            w.odom.messages[:-2] = []
        if w.state == "WALKING":
            await_walk = False
        if w.cmd_vels and w.state == "DONE" and w.sim_t < t_cmd_end:
            pass  # a stop between commands: the schedule goes on
        elif w.state == "DONE" and (w.goal_ats or await_walk):
            pass  # at rest between goals: the next goal (or the walk to the last one) is still to come
        elif w.state == "DONE":
            w.ok, w.reason = True, (f"walked {w.n_steps} steps in {w.sim_t:.2f} s sim time" if not w.cmd_vels else
                                    f"walked the {len(w.cmd_vels)} velocity commands in {w.sim_t:.2f} s sim time")
            finish_recording(w)
            break
        if w.state == "FALLEN":
            fail_fallen(w)
        if time.monotonic() > deadline_wall:
            raise WalkFailed(f"timeout: walk not finished after {w.args.timeout:.0f} s wall "
                             f"(t = {w.sim_t:.2f} s, state {w.state})")
        time.sleep(0.05)
    walk_t = max(0.0, w.sim_t - w.t_walk0)
    w.progress.update(walk_t, walk_t / max(1e-9, time.monotonic() - started), None, w.state, final=True)


def note_late_pushes(w: Walk) -> None:
    """A push that reached the sim after its tick makes the run not tick-exact: say so."""
    if not w.pushes or w.args.quiet:
        return
    for m in reversed(w.diag.messages):
        v = dg.diag_values(m, c.NODE_SIM)
        if v:
            if v.get(dg.LATE_PUSHES, "0") != "0":
                print(f"[{w.label}] note: {v[dg.LATE_PUSHES]} push(es) reached the sim after their time; "
                      "this run is not tick-exact")
            break


def run_walk(args: argparse.Namespace, probe: Any, domain_id: int, run_dir: Path, label: str,
             params: dict[str, dict[str, Any]], record: bool) -> WalkResult:
    """One walk through the nodes on ``domain_id`` (``probe``: the session's GraphProbe), its files in
    ``run_dir``; ``params`` gets walk.py's couplings.  Never leaves a node process behind."""
    run_dir.mkdir(parents=True, exist_ok=True)
    eff = effective_parameters(args, params)
    try:
        n_steps, duration = walk_length(eff, getattr(args, "goal", None))
    except ValueError as err:
        return WalkResult(label, False, str(err), run_dir, None, 0.0, 0.0, params, "not started", {}, {}, eff)
    w = Walk(args, probe, domain_id, run_dir, label, params, record, eff, n_steps, duration)
    try:
        start_nodes(w)
        wait_ready(w)
        read_parameters(w)
        reset_episode(w)
        prepare_inputs(w)
        walk_loop(w)
        note_late_pushes(w)
    except WalkFailed as err:
        w.ok, w.reason = False, str(err)
        if not args.quiet:
            print()
    finally:
        stop_and_collect(w)
    return collect_result(w)
