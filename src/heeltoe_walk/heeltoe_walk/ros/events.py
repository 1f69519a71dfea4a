"""What a walk publishes besides the nodes' own traffic: the ``--push`` pushes (up front, each
stamped with its sim time: the sim starts it at exactly that tick), the start request without
``autostart``, and on schedule while walking the ``--goal-at`` goals, the ``--garbage-at``
malformed commands, the ``--param-at`` parameter changes and the ``--cmd-vel`` command in force."""

from __future__ import annotations

import math
import time
from typing import Any

from heeltoe_msgs_py import contract as c
from heeltoe_walk.constants import NODES, SETTLE_S
from heeltoe_walk.ros.graph import all_acked
from heeltoe_walk.ros.walk import Walk
from heeltoe_walk.state import WalkFailed


def publish_garbage(cmd_pub: Any, goal_pub: Any, sim_t: float) -> tuple[int, int]:
    """Publish every malformed command of :mod:`heeltoe_walk.bad_commands` (each must be dropped
    and counted by the planner); returns (commands, goals) published."""
    from geometry_msgs.msg import PoseStamped, TwistStamped

    from heeltoe_msgs_py.conversions import sec_to_stamp
    from heeltoe_walk.bad_commands import BAD_CMD_VELS, BAD_GOALS

    for vx, vy, wz, dt in BAD_CMD_VELS:
        tw = TwistStamped()
        tw.header.stamp = sec_to_stamp(sim_t + dt)
        tw.header.frame_id = c.FRAME_BASE
        tw.twist.linear.x, tw.twist.linear.y, tw.twist.angular.z = vx, vy, wz
        cmd_pub.publish(tw)
    for frame, (x, y, z), (qx, qy, qz, qw) in BAD_GOALS:
        gm = PoseStamped()
        gm.header.frame_id = frame
        gm.pose.position.x, gm.pose.position.y, gm.pose.position.z = x, y, z
        gm.pose.orientation.x, gm.pose.orientation.y, gm.pose.orientation.z, gm.pose.orientation.w = qx, qy, qz, qw
        goal_pub.publish(gm)
    return len(BAD_CMD_VELS), len(BAD_GOALS)


def schedule_pushes(w: Walk) -> None:
    """The pushes, up front: each stamped with its sim time, which the sim schedules it for
    (tick-exact, whatever the wall clock does); after the reset, which drops pending pushes."""
    from heeltoe_msgs_py.conversions import arrays_to_wrench

    if not w.pushes:
        return
    w.wait_until(lambda: w.matched(w.push_pub, c.NODE_SIM), w.args.ready_timeout, "sim subscribed to /heeltoe_sim/push")
    for tp, fx, fy in w.pushes:
        w.push_pub.publish(arrays_to_wrench(tp, [fx, fy, 0.0], [0.0, 0.0, 0.0], c.FRAME_BASE))
        if not w.args.quiet:
            print(f"[{w.label}] push {fx:+.0f},{fy:+.0f} N (base_link) scheduled for t = {tp:.3f} s", flush=True)
    if not all_acked(w.push_pub, 10):
        raise WalkFailed("the sim did not acknowledge the pushes within 10 s")


def open_inputs(w: Walk) -> None:
    """The publishers of the scheduled goals and commands (matched to the planner), and /odom for
    the online summary's final pose."""
    timeout = w.args.ready_timeout
    if w.goal_ats or w.garbage_ats:
        from geometry_msgs.msg import PoseStamped

        w.goal_pub = w.probe.publisher(c.TOPIC_GOAL_POSE, PoseStamped)
        w.wait_until(lambda: w.matched(w.goal_pub, c.NODE_PLANNER), timeout, "planner subscribed to /goal_pose")
    if (w.param_ats or w.goal_ats or w.goal is not None) and not w.cmd_vels:
        from nav_msgs.msg import Odometry

        w.odom = w.probe.latest(c.TOPIC_ODOM, Odometry)
    if w.cmd_vels or w.garbage_ats:
        from geometry_msgs.msg import TwistStamped

        w.cmd_pub = w.probe.publisher(c.TOPIC_CMD_VEL, TwistStamped)
        w.wait_until(lambda: w.matched(w.cmd_pub, c.NODE_PLANNER), timeout, "planner subscribed to /cmd_vel")
        from nav_msgs.msg import Odometry

        w.odom = w.probe.latest(c.TOPIC_ODOM, Odometry)


def request_start(w: Walk) -> None:
    """Without ``autostart`` (and without ``--cmd-vel``): call /heeltoe_controller/start; it may
    still be refused for a moment ("no data yet" right after the reset): retried."""
    deadline_start = time.monotonic() + 10.0
    while not w.autostart and not w.cmd_vels:
        res = w.probe.call_trigger(c.SERVICE_START, timeout=10.0)
        if res.success or "in state WALKING" in res.message:  # (a retried call whose first response was lost)
            break
        if time.monotonic() > deadline_start:
            raise WalkFailed(f"/heeltoe_controller/start refused: {res.message}")
        w.check_alive()
        time.sleep(0.02)
    if not w.autostart and w.sim_time() >= SETTLE_S and not w.args.quiet:
        print(f"[{w.label}] note: the start request came after t = {SETTLE_S} s; this run is not tick-exact")


def prepare_inputs(w: Walk) -> None:
    """Everything published before the walk loop: pushes, input publishers, the start request."""
    schedule_pushes(w)
    open_inputs(w)
    request_start(w)


def publish_due(w: Walk, await_walk: bool) -> bool:
    """Publish what is due at the sim time ``w.sim_t`` (goals, malformed commands, parameter
    changes, the command in force); returns ``await_walk``: a goal published at rest (DONE) whose
    walk has not started yet."""
    from geometry_msgs.msg import PoseStamped, TwistStamped

    from heeltoe_msgs_py.conversions import sec_to_stamp

    sim_t, quiet, label = w.sim_t, w.args.quiet, w.label
    while w.goal_ats and sim_t + 1e-9 >= w.goal_ats[0][0]:  # --goal-at: a new goal while walking
        t_g, gx, gy, gyaw = w.goal_ats.pop(0)
        gm = PoseStamped()
        gm.header.frame_id = c.FRAME_ODOM
        gm.pose.position.x, gm.pose.position.y = gx, gy
        gm.pose.orientation.z, gm.pose.orientation.w = math.sin(0.5 * gyaw), math.cos(0.5 * gyaw)
        assert w.goal_pub is not None
        w.goal_pub.publish(gm)
        w.goal_log.append([t_g, sim_t, gx, gy, gyaw])
        if w.state == "DONE":  # at rest after a walk: the planner walks from there (a new walk)
            await_walk = True
        if not quiet:
            print(f"[{label}] t = {sim_t:.3f} s: goal ({gx}, {gy}, {gyaw}) published")
    while w.garbage_ats and sim_t + 1e-9 >= w.garbage_ats[0]:  # --garbage-at: malformed commands while walking
        assert w.cmd_pub is not None and w.goal_pub is not None
        w.garbage_log.append([w.garbage_ats.pop(0), sim_t, *publish_garbage(w.cmd_pub, w.goal_pub, sim_t)])
        if not quiet:
            print(f"[{label}] t = {sim_t:.3f} s: {w.garbage_log[-1][2]} malformed /cmd_vel and "
                  f"{w.garbage_log[-1][3]} malformed /goal_pose published")
    while w.param_ats and sim_t + 1e-9 >= w.param_ats[0][0]:  # --param-at: a parameter change while walking
        t_pa, node_key, pname, pvalue = w.param_ats.pop(0)
        try:
            res_pa = w.probe.set_parameters(NODES[node_key][1], {pname: pvalue})
            w.param_log.append([t_pa, sim_t, f"{node_key}.{pname}", pvalue, bool(res_pa[0].successful), res_pa[0].reason])
        except Exception as err:  # noqa: BLE001 - recorded; the walk goes on
            w.param_log.append([t_pa, sim_t, f"{node_key}.{pname}", pvalue, False, repr(err)])
        if not quiet:
            print(f"[{label}] t = {sim_t:.3f} s: {node_key}.{pname} := {pvalue!r}: {w.param_log[-1][4:]}")
    if w.cmd_pub is not None:  # the command in force at this sim time, stamped with it
        now_cmd = [cv for cv in w.cmd_vels if cv[0] <= sim_t + 1e-9]
        if now_cmd:
            tw = TwistStamped()
            tw.header.stamp = sec_to_stamp(sim_t)
            tw.header.frame_id = c.FRAME_BASE
            tw.twist.linear.x, tw.twist.linear.y, tw.twist.angular.z = now_cmd[-1][1:]
            w.cmd_pub.publish(tw)
    return await_walk
