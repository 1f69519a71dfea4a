"""The phases before the walk: wait until the nodes are ready (topics discovered, the plan (to the
``--goal``) received, never a fixed sleep), read back their parameters, and reset the sim to one
deterministic lockstep episode from t = 0."""

from __future__ import annotations

import math
from collections.abc import Callable

from heeltoe_msgs_py import contract as c
from heeltoe_msgs_py import diagnostics as dg
from heeltoe_walk.constants import NODES, SETTLE_S
from heeltoe_walk.ros.graph import all_acked
from heeltoe_walk.ros.walk import Walk
from heeltoe_walk.state import WalkFailed, time_resets


def send_goal(w: Walk) -> None:
    """``--goal``: publish it on /goal_pose once the planner listens, and wait for its plan."""
    from geometry_msgs.msg import PoseStamped

    assert w.goal is not None
    goal, timeout = w.goal, w.args.ready_timeout
    w.goal_pub = w.probe.publisher(c.TOPIC_GOAL_POSE, PoseStamped)
    w.wait_until(lambda: w.matched(w.goal_pub, c.NODE_PLANNER), timeout, "planner subscribed to /goal_pose")
    gmsg = PoseStamped()
    gmsg.header.frame_id = c.FRAME_ODOM
    gmsg.pose.position.x, gmsg.pose.position.y = goal[0], goal[1]
    gmsg.pose.orientation.z, gmsg.pose.orientation.w = math.sin(0.5 * goal[2]), math.cos(0.5 * goal[2])
    w.goal_pub.publish(gmsg)
    if not all_acked(w.goal_pub, timeout):
        raise WalkFailed(f"the planner did not acknowledge the goal within {timeout:.0f} s")

    def goal_planned() -> bool:
        for m in reversed(w.diag.messages[-20:]):
            v = dg.diag_values(m, c.NODE_PLANNER)
            if v and (dg.GOAL in v or v.get(dg.GOALS_REFUSED, "0") != "0"):
                if v.get(dg.GOALS_REFUSED, "0") != "0":
                    raise WalkFailed(f"the planner refused the goal: {v.get(dg.LAST_GOAL_REFUSAL)}")
                return v.get(dg.PLANNING) == "False" and v.get(dg.MESSAGE) == "plan published" and \
                    abs(float(v.get(dg.DURATION_S, "0")) - w.duration) < 1e-6
        return False

    w.wait_until(goal_planned, timeout, "planner published the plan to the goal")


def controller_ready(w: Walk, expected_samples: int) -> bool:
    """The controller holds the plan (IDLE, or walking it already with autostart); stores its diagnostics."""
    for m in reversed(w.diag.messages[-20:]):
        v = dg.diag_values(m, c.NODE_CONTROLLER)
        if v:
            w.ctrl_vals = v
            try:
                samples = int(float(v.get(dg.PLAN_SAMPLES, "0")))
            except ValueError:
                samples = 0
            # autostart may already walk the episode before the reset: fine, the reset ends it
            if w.goal is not None and abs(samples - expected_samples) > 1:
                return False
            if w.cmd_vels:  # no plan before the first command: the controller stands
                return w.autostart or dg.state_of(v) == "IDLE"
            return ((w.autostart or dg.state_of(v) == "IDLE") and samples > 0
                    and v.get(dg.PLAN_PENDING, "False") == "False")
    return False


def wait_ready(w: Walk) -> None:
    """Every node's endpoints discovered, the plan (to the goal) published and held by the controller."""
    node, timeout = w.probe.node, w.args.ready_timeout
    w.wait_until(lambda: node.count_publishers(c.TOPIC_PLAN_JOINT_TRAJECTORY.name) >= 1, timeout, "planner topics")
    if w.goal is not None:
        send_goal(w)
    w.wait_until(lambda: node.count_publishers(c.TOPIC_JOINT_STATES.name) >= 1, timeout, "sim /joint_states")
    w.wait_until(lambda: node.count_subscribers(c.TOPIC_JOINT_STATES.name) >= 2 if w.record
                 else node.count_subscribers(c.TOPIC_JOINT_STATES.name) >= 1,
                 timeout, "controller subscribed to /joint_states")
    w.wait_until(lambda: node.count_publishers(c.TOPIC_JOINT_COMMANDS.name) >= 1, timeout, "controller /joint_commands")
    w.wait_until(lambda: any(i.node_name == c.NODE_SIM
                             for i in node.get_subscriptions_info_by_topic(c.TOPIC_JOINT_COMMANDS.name)),
                 timeout, "sim subscribed to /joint_commands")
    expected_samples = int(round(w.duration / float(w.pl.get("sample_time", 0.005)))) + 1
    w.wait_until(lambda: controller_ready(w, expected_samples), timeout, "controller received the plan")
    w.phase("nodes_ready")  # imports, discovery, the plan, the controller's gains, lockstep


def read_parameters(w: Walk) -> None:
    """What each node runs with, from the node itself (its defaults, the yaml, the overrides)."""
    for key, (_, node_name, _) in NODES.items():
        try:
            w.actual[key] = w.probe.all_parameters(node_name, timeout=w.args.ready_timeout)
        except Exception as err:  # noqa: BLE001 - recorded in the summary; the walk goes on
            w.actual_error = f"{w.actual_error}; {node_name}: {err}" if w.actual_error else f"{node_name}: {err}"
    w.phase("read_parameters")


def sim_lockstepped_check(w: Walk) -> Callable[[], bool]:
    """A predicate: the sim steps in lockstep with the controller.

    The sim decides per tick, from ITS view of the graph, whether to wait for the controller;
    until it sees a /joint_commands publisher it free-runs on the wall clock, and once it waits,
    a command that does not reach it within lockstep_timeout is replaced by the held one.  A reset
    before the loop is closed (seen: the controller's readers not yet matched to the sim's writers
    although our probe saw every endpoint) makes the new episode's first ticks depend on the wall
    clock.  So: the controller answers (we see its commands), and then two sim diagnostics show it
    stepping on them (controller present, not holding, ticks advancing, no timeout)."""
    mark: list[int] = []  # len(diag.messages) when the controller's first command was seen

    def sim_lockstepped() -> bool:
        if not mark:
            if w.commands.last is None:
                return False
            mark.append(len(w.diag.messages))
        sims = [v for m in w.diag.messages[mark[0]:] if (v := dg.diag_values(m, c.NODE_SIM))][-2:]
        if len(sims) < 2 or not all(
            v.get(dg.CONTROLLER) == dg.CONTROLLER_PRESENT and v.get(dg.HOLDING) == "False" for v in sims
        ):
            return False
        try:
            return (int(sims[1][dg.TICKS]) > int(sims[0][dg.TICKS])
                    and sims[1][dg.LOCKSTEP_TIMEOUTS] == sims[0][dg.LOCKSTEP_TIMEOUTS])
        except (KeyError, ValueError):
            return False

    return sim_lockstepped


def reset_episode(w: Walk) -> None:
    """A deterministic episode: reset the world to t = 0 once everyone listens (the controller sees
    time go back and starts a new episode in IDLE).  The idle controller holds the plan's first
    sample (the whole-body balanced stand pose, trunk ~4 cm behind the feet); its start_delay
    (= SETTLE_S) with autostart makes the walk begin exactly SETTLE_S of sim time after the reset."""
    timeout = w.args.ready_timeout
    if not w.args.realtime:
        w.wait_until(sim_lockstepped_check(w), timeout, "sim stepping in lockstep with the controller")
    w.resets_before = time_resets(w.ctrl_vals)  # the controller's diagnostics of the old episode say <= this
    res = w.probe.call_trigger(c.SERVICE_RESET, timeout=10.0)
    if not res.success:
        raise WalkFailed(f"/heeltoe_sim/reset refused: {res.message}")
    # the controller has taken the new episode once it answers a tick stamped after the reset
    w.commands.clear()

    def answered_after_reset() -> bool:
        m = w.commands.last
        return m is not None and m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec < SETTLE_S
    w.wait_until(answered_after_reset, timeout, "controller answering the new episode")

    def new_episode_diag() -> bool:
        return any((v := dg.diag_values(m, c.NODE_CONTROLLER)) and time_resets(v) > w.resets_before
                   for m in w.diag.messages[-30:])
    w.wait_until(new_episode_diag, timeout, "controller diagnostics of the new episode")
    w.phase("reset")
