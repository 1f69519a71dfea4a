"""The end of a walk through the nodes (:func:`heeltoe_walk.ros.run.run_walk`'s last phases):
stop every node and close the bag (:func:`stop_and_collect`), then the walk's result with its
online summary and the nodes' exit codes (:func:`collect_result`)."""

from __future__ import annotations

import math
import time
from typing import Any

from heeltoe_walk.constants import NODE_STOP_TIMEOUT_S
from heeltoe_walk.ros.walk import Walk
from heeltoe_walk.state import WalkResult
from heeltoe_walk.summary import path_tracking


def stop_and_collect(w: Walk) -> None:
    """Stop every node (``ProcessGroup.stop_all``: SIGINT, NODE_STOP_TIMEOUT_S, SIGTERM, ..., SIGKILL),
    drain what the probe still has queued into the bag and close it, drop the probe's endpoints."""
    w.phase("walk")  # (or up to the failure)
    w.codes = w.group.stop_all(timeout=NODE_STOP_TIMEOUT_S)
    w.phase("stop_nodes")
    w.watchdog_nodes = shutdown_watchdog_nodes(w.group.procs)
    for name in w.watchdog_nodes:
        print(f"[{w.label}] note: {name}'s shutdown watchdog fired (exit code {w.codes.get(name)}); its thread "
              f"stacks are in {w.group.log_dir / (name + '.log')}")
    if w.recorder is not None:
        # the nodes are gone: let the probe's executor deliver what is still queued (it lags
        # behind on a loaded machine), then close the bag
        quiet_since, last_total = time.monotonic(), -1
        deadline_drain = time.monotonic() + 15.0
        while time.monotonic() < deadline_drain:
            total = sum(w.recorder.counts.values())
            if total != last_total:
                last_total, quiet_since = total, time.monotonic()
            elif time.monotonic() - quiet_since > 0.5:
                break
            time.sleep(0.05)
        w.recorder.stop()
        w.phase("close_bag")
    for sub in (w.clock, w.diag, w.zmp_meas, w.zmp_ref, w.commands, *([w.odom] if w.odom is not None else [])):
        w.probe.drop(sub)
    w.probe.node.destroy_publisher(w.push_pub)


def online_summary(w: Walk) -> dict[str, Any]:
    """summary.json's ``online`` entry of a walk with online inputs ({} otherwise)."""
    args = w.args
    if not (w.cmd_vels or w.param_log or getattr(args, "param_at", None) or w.goal_log or getattr(args, "goal_at", None)
            or w.goal is not None or w.garbage_log):
        return {}
    online: dict[str, Any] = {"cmd_vel": [list(cv) for cv in w.cmd_vels]}
    if w.goal is not None:
        online["goal"] = list(w.goal)
    online["param_at"] = w.param_log
    online["goal_at"] = w.goal_log
    online["garbage_at"] = w.garbage_log
    if w.odom is not None and w.odom.last is not None:
        pose = w.odom.last.pose.pose
        q = pose.orientation
        online["final_pose"] = [pose.position.x, pose.position.y,
                                math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))]
    online["path_tracking"] = path_tracking(online, w.sim_t)
    online["controller"] = {k: w.ctrl_vals.get(k) for k in (
        "plan_seq", "plan_updates_received", "plan_updates_applied", "plan_updates_late", "plan_updates_refused",
        "last_update_refusal", "plans_taken")}
    online["planner"] = w.planner_vals
    return online


def shutdown_watchdog_nodes(procs: Any) -> list[str]:
    """The nodes whose log has the shutdown watchdog's line (base_node: a stop that hung; the
    log then holds every thread's stack)."""
    from heeltoe_msgs_py.base_node import SHUTDOWN_WATCHDOG_MARK

    out = []
    for p in procs:
        try:
            if SHUTDOWN_WATCHDOG_MARK in p.log_path.read_text(errors="replace"):
                out.append(p.name)
        except OSError:
            pass
    return out


def collect_result(w: Walk) -> WalkResult:
    """The walk's result: a node that exited with a non-zero code at shutdown fails a walk that succeeded."""
    online = online_summary(w)
    bad_exit = {k: v for k, v in w.codes.items() if v not in (0, None)}
    if w.ok and bad_exit:
        name, code = next(iter(bad_exit.items()))
        w.ok, w.reason = False, f"node {name} exited with code {code} at shutdown"
        if name in w.watchdog_nodes:
            w.reason += " (its shutdown watchdog fired: thread stacks in its log)"
    res = w.result()
    res.online = online
    return res
