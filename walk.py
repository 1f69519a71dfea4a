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
import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent
CONFIG = ROOT / "config"

NODES = {
    "sim": ("sim_node", "heeltoe_sim", CONFIG / "sim.yaml"),
    "planner": ("planner_node", "heeltoe_planner", CONFIG / "planner.yaml"),
    "controller": ("controller_node", "heeltoe_controller", CONFIG / "controller.yaml"),
}
ALIASES = {"sim": "sim", "heeltoe_sim": "sim", "planner": "planner", "heeltoe_planner": "planner",
           "controller": "controller", "heeltoe_controller": "controller"}


SETTLE_S = 3.0  # [s] sim time the robot holds the plan's first pose before the walk starts
NODE_STOP_TIMEOUT_S = 5.0  # [s] wall: SIGINT, this long, SIGTERM, this long, SIGKILL (2 s: the sim was -9'd on a slow machine)
FALL_LINGER_S = 1.0  # [s] wall: after a fall, the nodes keep running this long before walk.py stops them
RECORD_WAIT_TOPICS = ("/joint_states", "/heeltoe_sim/odom", "/l_ankle_ft/wrench", "/r_ankle_ft/wrench",
                      "/joint_commands", "/heeltoe_controller/zmp_measured", "/heeltoe_controller/zmp_reference")
CMD_VEL_END_S = 1.0  # [s] --cmd-vel: the run ends once the robot is at rest (DONE) this long after the last command
RECORD_MARGIN_S = 0.2  # [s] sim time recorded past the plan's end before the nodes are stopped


class WalkFailed(RuntimeError):
    """The walk did not succeed; the message is the one-line reason."""


def parse_value(text: str) -> Any:
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def parse_params(items: list[str]) -> dict[str, dict[str, Any]]:
    """``node.name:=value`` -> {node: {name: value}}; node is sim/planner/controller (or the node name)."""
    out: dict[str, dict[str, Any]] = {k: {} for k in NODES}
    for item in items:
        if ":=" not in item or "." not in item.split(":=", 1)[0]:
            raise SystemExit(f"--param expects node.name:=value, got '{item}'")
        key, value = item.split(":=", 1)
        node, name = key.split(".", 1)
        if node not in ALIASES:
            raise SystemExit(f"--param: unknown node '{node}' (one of {sorted(set(ALIASES))})")
        out[ALIASES[node]][name] = parse_value(value)
    return out


def declared_parameter_names() -> dict[str, tuple[str, ...]]:
    """Every parameter name of each node (key of NODES), from the nodes' own declarations."""
    from heeltoe_controller.node import parameter_names as controller_names
    from heeltoe_planner.node import parameter_names as planner_names

    # pybullet writes its build-time banner to stderr (fd 2) when the sim node's module loads it
    sys.stderr.flush()
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        from heeltoe_sim.node import parameter_names as sim_names
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return {"sim": sim_names(), "planner": planner_names(), "controller": controller_names()}


def unknown_parameters(params: dict[str, dict[str, Any]], declared: dict[str, tuple[str, ...]] | None = None) -> str:
    """One line naming every parameter of ``params`` ({node: {name: value}}) and of the nodes'
    ``config/*.yaml`` that its node does not declare, with the closest declared names; "" if none."""
    from heeltoe_msgs_py.parameter_names import unknown_parameter_reason

    declared = declared_parameter_names() if declared is None else declared
    reasons = []
    for key, (_, node_name, yaml_path) in NODES.items():
        for name in load_yaml_params(yaml_path, node_name):
            if name not in declared[key]:
                reasons.append(f"{yaml_path.name}: " + unknown_parameter_reason(key, name, declared[key]))
        for name in params.get(key, {}):
            if name not in declared[key]:
                reasons.append(unknown_parameter_reason(key, name, declared[key]))
    return "; ".join(reasons)


def load_profile(name: str) -> dict[str, dict[str, Any]]:
    """config/<name>.yaml as per-node overrides ({"planner": {...}, "controller": {...}, ...})."""
    path = CONFIG / f"{name}.yaml"
    if not path.is_file():
        raise SystemExit(f"--profile {name}: no {path}")
    return {key: load_yaml_params(path, node) for key, (_, node, _) in NODES.items()}


def parse_push(text: str) -> tuple[float, float, float]:
    try:
        t, f = text.split(":", 1)
        fx, fy = (float(v) for v in f.split(","))
        if not (math.isfinite(float(t)) and float(t) >= 0.0 and math.isfinite(fx) and math.isfinite(fy)):
            raise ValueError("not finite or TIME < 0")
        return float(t), fx, fy
    except ValueError as err:
        raise SystemExit(
            f"--push expects TIME:FX,FY (sim time >= 0 [s], force on base_link [N], e.g. 5.5:60,0), got '{text}'"
        ) from err


def parse_prefix(text: str) -> tuple[str, str]:
    """``NODE=CMD`` of ``--node-prefix``."""
    node, sep, cmd = text.partition("=")
    if not sep or ALIASES.get(node.strip()) is None or not cmd.strip():
        raise argparse.ArgumentTypeError(f"--node-prefix '{text}': expected NODE=CMD with NODE one of sim, planner, controller")
    return ALIASES[node.strip()], cmd.strip()


def load_yaml_params(path: Path, node_name: str) -> dict[str, Any]:
    import yaml

    data = yaml.safe_load(path.read_text()) or {}
    return dict((data.get(node_name) or {}).get("ros__parameters") or {})


@dataclass
class WalkResult:
    label: str
    ok: bool
    reason: str
    run_dir: Path
    bag: Path | None
    wall_s: float
    sim_s: float
    params: dict[str, dict[str, Any]]
    final_state: str
    controller_diag: dict[str, str] = field(default_factory=dict)
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    effective: dict[str, dict[str, Any]] = field(default_factory=dict)  # yaml defaults + overrides
    actual: dict[str, dict[str, Any]] = field(default_factory=dict)  # read back from the running nodes
    actual_error: str = ""  # why a node's parameters could not be read back
    online: dict[str, Any] = field(default_factory=dict)  # --cmd-vel: the commands, final pose, updates
    phases: dict[str, float] = field(default_factory=dict)  # wall seconds of each phase of the run


class Progress:
    """One-line progress bar on a TTY; sparse lines otherwise (CI logs)."""

    def __init__(self, label: str, total_s: float, n_steps: int, start_time: float, step_time: float, quiet: bool):
        self.label, self.total_s, self.n_steps = label, total_s, n_steps
        self.start_time, self.step_time, self.quiet = start_time, step_time, quiet
        self.tty = sys.stdout.isatty()
        self._last_print = 0.0

    def step_of(self, t: float) -> int:
        if t < self.start_time:
            return 0
        return int(min(self.n_steps, math.floor((t - self.start_time) / self.step_time) + 1))

    def update(self, t: float, rtf: float, zmp_err_mm: float | None, state: str, final: bool = False) -> None:
        if self.quiet:
            return
        frac = max(0.0, min(1.0, t / self.total_s)) if self.total_s > 0 else 0.0
        width = 28
        bar = "#" * int(frac * width) + "." * (width - int(frac * width))
        err = f"{zmp_err_mm:5.1f} mm" if zmp_err_mm is not None else "   -   "
        line = (f"[{self.label}] [{bar}] step {self.step_of(t):2d}/{self.n_steps}  t={t:6.2f}/{self.total_s:.2f} s"
                f"  RTF {rtf:4.2f}x  ZMP err {err}  {state:<8}")
        now = time.monotonic()
        if self.tty:
            sys.stdout.write("\r" + line + ("\n" if final else ""))
            sys.stdout.flush()
        elif final or now - self._last_print > 5.0:
            print(line, flush=True)
            self._last_print = now


def effective_parameters(args: argparse.Namespace, params: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each node's effective parameters (its yaml + the overrides ``params``) with the couplings
    walk.py keeps consistent; the couplings it sets are added to ``params`` too (what the nodes are
    started with): the sim's control rate and stand height follow the controller and the planner,
    the controller starts itself at SETTLE_S of sim time (autostart: no /start request whose
    wall-clock arrival could make the start tick vary; ``controller.autostart:=false`` calls
    /heeltoe_controller/start instead), --realtime and --gui, and --cmd-vel / --goal start the
    planner without a plan (else the controller could start the fixed walk before the command or
    the goal arrives, and the goal would become an update of it)."""
    eff = {k: load_yaml_params(NODES[k][2], NODES[k][1]) for k in NODES}
    for k in NODES:
        eff[k].update(params.get(k, {}))

    def couple(node: str, name: str, value: Any) -> None:
        if name not in params.get(node, {}):
            params.setdefault(node, {})[name] = value
            eff[node][name] = value

    couple("sim", "control_rate_hz", float(eff["controller"].get("rate_hz", 200.0)))
    couple("sim", "stand_height", float(eff["planner"].get("trunk_height", 0.55)))
    couple("controller", "start_delay", SETTLE_S)
    couple("controller", "autostart", True)
    if args.realtime:
        params.setdefault("sim", {})["lockstep"] = False
        eff["sim"]["lockstep"] = False
    if args.gui:
        params.setdefault("sim", {})["gui"] = True
    if getattr(args, "cmd_vel", None) or getattr(args, "goal", None) is not None:
        couple("planner", "initial_plan", False)
    return eff


def walk_length(eff: dict[str, dict[str, Any]], goal: tuple[float, float, float] | None) -> tuple[int, float]:
    """(steps, duration [s]) of the walk the nodes will plan: the planner's ``n_steps``, or with
    ``goal`` the footsteps to it (``eff["planner"]["n_steps"]`` is then set to their count, for the
    metrics; the nodes keep theirs).  Raises ValueError with the planner's own reason when it would
    refuse the goal or the parameters (the node would publish no plan)."""
    from heeltoe_msgs_py.robot import load_robot
    from heeltoe_planner.params import PlanningError, WalkParams
    from heeltoe_planner.plan import make_plan

    pl = eff["planner"]
    try:
        wp = WalkParams(**{k: v for k, v in pl.items() if k in WalkParams.__dataclass_fields__})
    except (PlanningError, TypeError) as err:
        raise ValueError(f"planner refuses the parameters: {err}") from None
    n_steps = wp.n_steps
    if goal is not None:  # --goal: the planner plans the footsteps to it (issue #14); count them here
        from heeltoe_planner.commands import goal_footsteps
        from heeltoe_planner.gait import RIGHT
        from heeltoe_planner.turning import stand_feet

        try:
            n_steps = len(goal_footsteps(stand_feet(wp), RIGHT, goal, wp, robot=load_robot()))
        except PlanningError as err:
            raise ValueError(f"planner refuses the goal: {err}") from None
        pl["n_steps"] = n_steps  # the metrics count the goal's steps (a goal's count may be odd)
    try:
        make_plan(wp, load_robot(), whole_body=False)
    except PlanningError as err:
        raise ValueError(f"planner refuses the parameters: {err}") from None
    return n_steps, float(pl.get("start_time", 0.7)) + n_steps * float(pl.get("step_time", 1.0)) + float(pl.get("end_time", 0.8))


def run_walk(args: argparse.Namespace, probe: Any, domain_id: int, run_dir: Path, label: str,
             params: dict[str, dict[str, Any]], record: bool) -> WalkResult:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from heeltoe_msgs_py import contract as c
    from heeltoe_msgs_py import diagnostics as dg
    from heeltoe_msgs_py.conversions import arrays_to_wrench
    from heeltoe_msgs_py.harness_node import ProcessGroup

    run_dir.mkdir(parents=True, exist_ok=True)
    eff = effective_parameters(args, params)
    autostart = bool(eff["controller"].get("autostart", False))
    cmd_vels = sorted(getattr(args, "cmd_vel", None) or [])
    param_ats = sorted(getattr(args, "param_at", None) or [], key=lambda pa: pa[0])
    goal_ats = sorted(getattr(args, "goal_at", None) or [])
    garbage_ats = sorted(getattr(args, "garbage_at", None) or [])
    garbage_log: list[list[Any]] = []
    goal_log: list[list[float]] = []
    goal_pub = None
    param_log: list[list[Any]] = []
    pl = eff["planner"]
    goal = getattr(args, "goal", None)
    try:
        n_steps, duration = walk_length(eff, goal)
    except ValueError as err:
        return WalkResult(label, False, str(err), run_dir, None, 0.0, 0.0, params, "not started", {}, {}, eff)

    group = ProcessGroup(run_dir / "logs", domain_id=domain_id)
    bag_path = run_dir / "walk.mcap" if record else None
    recorder = None
    clock = probe.collect(c.TOPIC_CLOCK, Clock)
    diag = probe.collect(c.TOPIC_DIAGNOSTICS, DiagnosticArray)
    zmp_meas = probe.collect(c.TOPIC_ZMP_MEASURED, PointStamped)
    zmp_ref = probe.collect(c.TOPIC_ZMP_REFERENCE, PointStamped)
    push_pub = probe.publisher(c.TOPIC_PUSH, WrenchStamped)
    commands = probe.collect(c.TOPIC_JOINT_COMMANDS, JointState)
    pushes = sorted(args.push or [])
    t_wall0 = time.monotonic()
    phases: dict[str, float] = {}
    phase_t = [t_wall0]

    def phase(name: str) -> None:
        """End the phase ``name`` (summary.json's ``phases_s``: where a run's wall time goes)."""
        now = time.monotonic()
        phases[name] = round(now - phase_t[0], 3)
        phase_t[0] = now

    state = "?"
    sim_t = 0.0
    ok, reason = False, ""
    ctrl_vals: dict[str, str] = {}
    planner_vals: dict[str, str] = {}
    odom: Any = None
    actual: dict[str, dict[str, Any]] = {}
    actual_error = ""
    try:
        if record:
            from heeltoe_msgs_py.recorder_node import Recorder

            assert bag_path is not None  # set whenever record is
            recorder = Recorder(probe.node, bag_path)
            recorder.start()
        relay_args: list[str] = []
        if args.lockstep_relay:
            # a misbehaving link between sim and controller (tools/lockstep_relay.py): the
            # controller's lockstep topics are remapped onto the relay's
            from heeltoe_msgs_py.harness_node import NodeProcess

            relay_args = ["-r", f"{c.TOPIC_JOINT_STATES.name}:=/relay{c.TOPIC_JOINT_STATES.name}",
                          "-r", f"{c.TOPIC_JOINT_COMMANDS.name}:=/relay{c.TOPIC_JOINT_COMMANDS.name}"]
            relay = NodeProcess("lockstep_relay", [sys.executable, str(ROOT / "tools" / "lockstep_relay.py"),
                                                   "--impair", args.lockstep_relay], dict(group.env), group.log_dir)
            group.procs.append(relay.start())
        prefixes = dict(args.node_prefix or [])
        for key in ("sim", "planner", "controller"):
            exe, node_name, yaml_path = NODES[key]
            group.start(exe, name=node_name, params=params.get(key, {}), params_files=[yaml_path],
                        extra_args=relay_args if key == "controller" else (), prefix=prefixes.get(key, "").split())
        phase("start_processes")
        progress = Progress(
            label, duration, n_steps, float(pl.get("start_time", 0.7)), float(pl.get("step_time", 1.0)), args.quiet
        )

        def check_alive() -> None:
            dead = group.dead()
            if dead:
                p = dead[0]
                tail = p.tail(8).strip().splitlines()
                why = tail[-1] if tail else "no output"
                raise WalkFailed(f"node {p.name} died (exit code {p.returncode()}): {why}")

        def wait_until(pred: Any, timeout: float, what: str) -> None:
            deadline = time.monotonic() + timeout
            while not pred():
                check_alive()
                if time.monotonic() > deadline:
                    raise WalkFailed(f"timeout: {what} not within {timeout:.0f} s")
                time.sleep(0.02)

        node = probe.node

        def matched(pub: Any, node_name: str) -> bool:
            """``pub`` has matched ``node_name``'s subscription: that node's reader is in the graph and
            the writer counts it besides walk.py's own recorder (which subscribes to every recorded
            topic; counting readers alone would let a command go out before the node listens)."""
            mine = int(recorder is not None and any(t.name == pub.topic_name for t in c.RECORDED_TOPICS))
            return (pub.get_subscription_count() >= 1 + mine
                    and any(i.node_name == node_name for i in node.get_subscriptions_info_by_topic(pub.topic_name)))

        wait_until(lambda: node.count_publishers(c.TOPIC_PLAN_JOINT_TRAJECTORY.name) >= 1, args.ready_timeout, "planner topics")
        if goal is not None:
            from geometry_msgs.msg import PoseStamped

            goal_pub = probe.publisher(c.TOPIC_GOAL_POSE, PoseStamped)
            wait_until(lambda: matched(goal_pub, c.NODE_PLANNER), args.ready_timeout, "planner subscribed to /goal_pose")
            gmsg = PoseStamped()
            gmsg.header.frame_id = c.FRAME_ODOM
            gmsg.pose.position.x, gmsg.pose.position.y = goal[0], goal[1]
            gmsg.pose.orientation.z, gmsg.pose.orientation.w = math.sin(0.5 * goal[2]), math.cos(0.5 * goal[2])
            goal_pub.publish(gmsg)
            if not goal_pub.wait_for_all_acked(timeout=Duration(seconds=args.ready_timeout)):
                raise WalkFailed(f"the planner did not acknowledge the goal within {args.ready_timeout:.0f} s")

            def goal_planned() -> bool:
                for m in reversed(diag.messages[-20:]):
                    v = dg.diag_values(m, c.NODE_PLANNER)
                    if v and (dg.GOAL in v or v.get(dg.GOALS_REFUSED, "0") != "0"):
                        if v.get(dg.GOALS_REFUSED, "0") != "0":
                            raise WalkFailed(f"the planner refused the goal: {v.get(dg.LAST_GOAL_REFUSAL)}")
                        return v.get(dg.PLANNING) == "False" and v.get(dg.MESSAGE) == "plan published" and \
                            abs(float(v.get(dg.DURATION_S, "0")) - duration) < 1e-6
                return False

            wait_until(goal_planned, args.ready_timeout, "planner published the plan to the goal")
        wait_until(lambda: node.count_publishers(c.TOPIC_JOINT_STATES.name) >= 1, args.ready_timeout, "sim /joint_states")
        wait_until(lambda: node.count_subscribers(c.TOPIC_JOINT_STATES.name) >= 2 if record
                   else node.count_subscribers(c.TOPIC_JOINT_STATES.name) >= 1,
                   args.ready_timeout, "controller subscribed to /joint_states")
        wait_until(lambda: node.count_publishers(c.TOPIC_JOINT_COMMANDS.name) >= 1, args.ready_timeout,
                   "controller /joint_commands")
        wait_until(lambda: any(i.node_name == c.NODE_SIM
                               for i in node.get_subscriptions_info_by_topic(c.TOPIC_JOINT_COMMANDS.name)),
                   args.ready_timeout, "sim subscribed to /joint_commands")

        expected_samples = int(round(duration / float(pl.get("sample_time", 0.005)))) + 1

        def controller_ready() -> bool:
            nonlocal ctrl_vals
            for m in reversed(diag.messages[-20:]):
                v = dg.diag_values(m, c.NODE_CONTROLLER)
                if v:
                    ctrl_vals = v
                    try:
                        samples = int(float(v.get(dg.PLAN_SAMPLES, "0")))
                    except ValueError:
                        samples = 0
                    # autostart may already walk the episode before the reset: fine, the reset ends it
                    if goal is not None and abs(samples - expected_samples) > 1:
                        return False
                    if cmd_vels:  # no plan before the first command: the controller stands
                        return autostart or dg.state_of(v) == "IDLE"
                    return ((autostart or dg.state_of(v) == "IDLE") and samples > 0
                            and v.get(dg.PLAN_PENDING, "False") == "False")
            return False

        def sim_time() -> float:
            m = clock.last
            return 0.0 if m is None else m.clock.sec + 1e-9 * m.clock.nanosec

        wait_until(controller_ready, args.ready_timeout, "controller received the plan")
        phase("nodes_ready")  # imports, discovery, the plan, the controller's gains, lockstep
        # what each node runs with, from the node itself (its defaults, the yaml, the overrides)
        for key, (_, node_name, _) in NODES.items():
            try:
                actual[key] = probe.all_parameters(node_name, timeout=args.ready_timeout)
            except Exception as err:  # noqa: BLE001 - recorded in the summary; the walk goes on
                actual_error = f"{actual_error}; {node_name}: {err}" if actual_error else f"{node_name}: {err}"
        phase("read_parameters")

        mark: list[int] = []  # len(diag.messages) when the controller's first command was seen

        def sim_lockstepped() -> bool:
            # The sim decides per tick, from ITS view of the graph, whether to wait for the
            # controller; until it sees a /joint_commands publisher it free-runs on the wall
            # clock, and once it waits, a command that does not reach it within lockstep_timeout
            # is replaced by the held one.  A reset before the loop is closed (seen: the
            # controller's readers not yet matched to the sim's writers although our probe saw
            # every endpoint) makes the new episode's first ticks depend on the wall clock.  So:
            # the controller answers (we see its commands), and then two sim diagnostics show
            # it stepping on them (controller present, not holding, ticks advancing, no timeout).
            if not mark:
                if commands.last is None:
                    return False
                mark.append(len(diag.messages))
            sims = [v for m in diag.messages[mark[0]:] if (v := dg.diag_values(m, c.NODE_SIM))][-2:]
            if len(sims) < 2 or not all(
                v.get(dg.CONTROLLER) == dg.CONTROLLER_PRESENT and v.get(dg.HOLDING) == "False" for v in sims
            ):
                return False
            try:
                return (int(sims[1][dg.TICKS]) > int(sims[0][dg.TICKS])
                        and sims[1][dg.LOCKSTEP_TIMEOUTS] == sims[0][dg.LOCKSTEP_TIMEOUTS])
            except (KeyError, ValueError):
                return False
        if not args.realtime:
            wait_until(sim_lockstepped, args.ready_timeout, "sim stepping in lockstep with the controller")
        # A deterministic episode: reset the world to t = 0 now that everyone listens (the
        # controller sees time go back and starts a new episode in IDLE).  The idle controller
        # holds the plan's first sample (the whole-body balanced stand pose, trunk ~4 cm behind
        # the feet); its start_delay (= SETTLE_S, set above) with autostart makes the walk begin
        # exactly SETTLE_S of sim time after the reset.
        def time_resets(v: dict[str, str]) -> int:
            try:
                return int(float(v.get(dg.TIME_RESETS, "0")))
            except ValueError:
                return 0
        resets_before = time_resets(ctrl_vals)  # the controller's diagnostics of the old episode say <= this
        res = probe.call_trigger(c.SERVICE_RESET, timeout=10.0)
        if not res.success:
            raise WalkFailed(f"/heeltoe_sim/reset refused: {res.message}")
        # the controller has taken the new episode once it answers a tick stamped after the reset
        commands.clear()

        def answered_after_reset() -> bool:
            m = commands.last
            return m is not None and m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec < SETTLE_S
        wait_until(answered_after_reset, args.ready_timeout, "controller answering the new episode")

        def new_episode_diag() -> bool:
            return any((v := dg.diag_values(m, c.NODE_CONTROLLER)) and time_resets(v) > resets_before
                       for m in diag.messages[-30:])
        wait_until(new_episode_diag, args.ready_timeout, "controller diagnostics of the new episode")
        phase("reset")
        # the pushes, up front: each stamped with its sim time, which the sim schedules it for
        # (tick-exact, whatever the wall clock does); after the reset, which drops pending pushes
        if pushes:
            wait_until(lambda: matched(push_pub, c.NODE_SIM), args.ready_timeout, "sim subscribed to /heeltoe_sim/push")
            for tp, fx, fy in pushes:
                push_pub.publish(arrays_to_wrench(tp, [fx, fy, 0.0], [0.0, 0.0, 0.0], c.FRAME_BASE))
                if not args.quiet:
                    print(f"[{label}] push {fx:+.0f},{fy:+.0f} N (base_link) scheduled for t = {tp:.3f} s", flush=True)
            if not push_pub.wait_for_all_acked(timeout=Duration(seconds=10)):
                raise WalkFailed("the sim did not acknowledge the pushes within 10 s")
        cmd_pub = None
        if goal_ats or garbage_ats:
            from geometry_msgs.msg import PoseStamped

            goal_pub = probe.publisher(c.TOPIC_GOAL_POSE, PoseStamped)
            wait_until(lambda: matched(goal_pub, c.NODE_PLANNER), args.ready_timeout, "planner subscribed to /goal_pose")
        if (param_ats or goal_ats or goal is not None) and not cmd_vels:
            from nav_msgs.msg import Odometry

            odom = probe.collect(c.TOPIC_ODOM, Odometry)
        if cmd_vels or garbage_ats:
            from geometry_msgs.msg import TwistStamped

            cmd_pub = probe.publisher(c.TOPIC_CMD_VEL, TwistStamped)
            wait_until(lambda: matched(cmd_pub, c.NODE_PLANNER), args.ready_timeout, "planner subscribed to /cmd_vel")
            from nav_msgs.msg import Odometry

            odom = probe.collect(c.TOPIC_ODOM, Odometry)
        t_cmd_end = cmd_vels[-1][0] + CMD_VEL_END_S if cmd_vels else 0.0
        # /start may still be refused for a moment ("no data yet" right after the reset): retry
        deadline_start = time.monotonic() + 10.0
        while not autostart and not cmd_vels:
            res = probe.call_trigger(c.SERVICE_START, timeout=10.0)
            if res.success or "in state WALKING" in res.message:  # (a retried call whose first response was lost)
                break
            if time.monotonic() > deadline_start:
                raise WalkFailed(f"/heeltoe_controller/start refused: {res.message}")
            check_alive()
            time.sleep(0.02)
        if not autostart and sim_time() >= SETTLE_S and not args.quiet:
            print(f"[{label}] note: the start request came after t = {SETTLE_S} s; this run is not tick-exact")
        # walk
        deadline_wall = time.monotonic() + args.timeout
        started = time.monotonic()
        t_walk0 = float(eff["controller"].get("start_delay", SETTLE_S))
        await_walk = False  # a --goal-at published at rest: its walk has not started yet
        while True:
            check_alive()
            if clock.last is not None:
                sim_t = clock.last.clock.sec + 1e-9 * clock.last.clock.nanosec
            for m in reversed(diag.messages[-10:]):
                if (cmd_vels or param_log or param_ats or goal_ats or goal_log) and (pv := dg.diag_values(m, c.NODE_PLANNER)):
                    planner_vals = pv
            for m in reversed(diag.messages[-10:]):
                v = dg.diag_values(m, c.NODE_CONTROLLER)
                if v and time_resets(v) > resets_before:  # not a late one of the old episode (autostart may have walked it)
                    ctrl_vals = v
                    break
            diag.messages[:-10] = []
            state = dg.state_of(ctrl_vals)
            zmp_err = None
            if zmp_meas.last is not None and zmp_ref.last is not None:
                a, b = zmp_meas.last.point, zmp_ref.last.point
                zmp_err = 1000.0 * math.hypot(a.x - b.x, a.y - b.y)
            zmp_meas.messages[:-2] = []
            zmp_ref.messages[:-2] = []
            clock.messages[:-2] = []
            commands.messages[:-2] = []
            wall = time.monotonic() - started
            walk_t = max(0.0, sim_t - t_walk0)
            progress.update(walk_t, walk_t / wall if wall > 0 else 0.0, zmp_err, state)
            while goal_ats and sim_t + 1e-9 >= goal_ats[0][0]:  # --goal-at: a new goal while walking
                t_g, gx, gy, gyaw = goal_ats.pop(0)
                gm = PoseStamped()
                gm.header.frame_id = c.FRAME_ODOM
                gm.pose.position.x, gm.pose.position.y = gx, gy
                gm.pose.orientation.z, gm.pose.orientation.w = math.sin(0.5 * gyaw), math.cos(0.5 * gyaw)
                assert goal_pub is not None
                goal_pub.publish(gm)
                goal_log.append([t_g, sim_t, gx, gy, gyaw])
                if state == "DONE":  # at rest after a walk: the planner walks from there (a new walk)
                    await_walk = True
                if not args.quiet:
                    print(f"[{label}] t = {sim_t:.3f} s: goal ({gx}, {gy}, {gyaw}) published")
            while garbage_ats and sim_t + 1e-9 >= garbage_ats[0]:  # --garbage-at: malformed commands while walking
                assert cmd_pub is not None and goal_pub is not None
                garbage_log.append([garbage_ats.pop(0), sim_t, *publish_garbage(cmd_pub, goal_pub, sim_t)])
                if not args.quiet:
                    print(f"[{label}] t = {sim_t:.3f} s: {garbage_log[-1][2]} malformed /cmd_vel and "
                          f"{garbage_log[-1][3]} malformed /goal_pose published")
            while param_ats and sim_t + 1e-9 >= param_ats[0][0]:  # --param-at: a parameter change while walking
                t_pa, node_key, pname, pvalue = param_ats.pop(0)
                try:
                    res_pa = probe.set_parameters(NODES[node_key][1], {pname: pvalue})
                    param_log.append([t_pa, sim_t, f"{node_key}.{pname}", pvalue, bool(res_pa[0].successful),
                                      res_pa[0].reason])
                except Exception as err:  # noqa: BLE001 - recorded; the walk goes on
                    param_log.append([t_pa, sim_t, f"{node_key}.{pname}", pvalue, False, repr(err)])
                if not args.quiet:
                    print(f"[{label}] t = {sim_t:.3f} s: {node_key}.{pname} := {pvalue!r}: {param_log[-1][4:]}")
            if cmd_pub is not None:  # the command in force at this sim time, stamped with it
                from heeltoe_msgs_py.conversions import sec_to_stamp

                now_cmd = [cv for cv in cmd_vels if cv[0] <= sim_t + 1e-9]
                if now_cmd:
                    tw = TwistStamped()
                    tw.header.stamp = sec_to_stamp(sim_t)
                    tw.header.frame_id = c.FRAME_BASE
                    tw.twist.linear.x, tw.twist.linear.y, tw.twist.angular.z = now_cmd[-1][1:]
                    cmd_pub.publish(tw)
            if odom is not None:
                odom.messages[:-2] = []
            if state == "WALKING":
                await_walk = False
            if cmd_vels and state == "DONE" and sim_t < t_cmd_end:
                pass  # a stop between commands: the schedule goes on
            elif state == "DONE" and (goal_ats or await_walk):
                pass  # at rest between goals: the next goal (or the walk to the last one) is still to come
            elif state == "DONE":
                ok, reason = True, (f"walked {n_steps} steps in {sim_t:.2f} s sim time" if not cmd_vels else
                                    f"walked the {len(cmd_vels)} velocity commands in {sim_t:.2f} s sim time")
                # the recording must cover the whole walk: on a loaded machine our executor lags
                # the sim by tens of ms, and what the sim sent but we had not received yet when
                # its process stops is lost (seen: the last 70 ms, so the metrics' window varied)
                t_need = (t_walk0 + duration if not cmd_vels else sim_t) + RECORD_MARGIN_S
                deadline_rec = time.monotonic() + 10.0
                while record and sim_time() < t_need and time.monotonic() < deadline_rec:
                    check_alive()
                    time.sleep(0.02)
                # and every state stream the metrics read has reached t_need in the recorder
                # itself (its subscriptions are served after /clock's on a loaded machine)
                need_ns = int(t_need * 1e9)
                while recorder is not None and time.monotonic() < deadline_rec and any(
                    (recorder.newest_stamp_ns(tp) or -1) < need_ns for tp in RECORD_WAIT_TOPICS
                ):
                    check_alive()
                    time.sleep(0.02)
                break
            if state == "FALLEN":
                # keep the graph up a moment: the controller's held commands after the fall reach
                # the bag (and every subscriber) before the nodes are stopped
                linger = time.monotonic() + FALL_LINGER_S
                while time.monotonic() < linger:
                    check_alive()
                    time.sleep(0.02)
                why = ctrl_vals.get(dg.REASON, ctrl_vals.get(dg.MESSAGE, ""))
                raise WalkFailed(f"fell at t = {sim_t - t_walk0:.2f} s into the walk ({why})")
            if time.monotonic() > deadline_wall:
                raise WalkFailed(f"timeout: walk not finished after {args.timeout:.0f} s wall (t = {sim_t:.2f} s, state {state})")
            time.sleep(0.05)
        walk_t = max(0.0, sim_t - t_walk0)
        progress.update(walk_t, walk_t / max(1e-9, time.monotonic() - started), None, state, final=True)
        if pushes and not args.quiet:
            for m in reversed(diag.messages):
                v = dg.diag_values(m, c.NODE_SIM)
                if v:
                    if v.get(dg.LATE_PUSHES, "0") != "0":
                        print(f"[{label}] note: {v[dg.LATE_PUSHES]} push(es) reached the sim after their time; "
                              "this run is not tick-exact")
                    break
    except WalkFailed as err:
        ok, reason = False, str(err)
        if not args.quiet:
            print()
    finally:
        phase("walk")  # (or up to the failure)
        codes = group.stop_all(timeout=NODE_STOP_TIMEOUT_S)
        phase("stop_nodes")
        if recorder is not None:
            # the nodes are gone: let the probe's executor deliver what is still queued (it lags
            # behind on a loaded machine), then close the bag
            quiet_since, last_total = time.monotonic(), -1
            deadline_drain = time.monotonic() + 15.0
            while time.monotonic() < deadline_drain:
                total = sum(recorder.counts.values())
                if total != last_total:
                    last_total, quiet_since = total, time.monotonic()
                elif time.monotonic() - quiet_since > 0.5:
                    break
                time.sleep(0.05)
            recorder.stop()
            phase("close_bag")
        for sub in (clock, diag, zmp_meas, zmp_ref, commands, *([odom] if odom is not None else [])):
            probe.node.destroy_subscription(sub.subscription)
        probe.node.destroy_publisher(push_pub)
    online: dict[str, Any] = {}
    if cmd_vels or param_log or getattr(args, "param_at", None) or goal_log or getattr(args, "goal_at", None) \
            or goal is not None or garbage_log:
        online["cmd_vel"] = [list(cv) for cv in cmd_vels]
        if goal is not None:
            online["goal"] = list(goal)
        online["param_at"] = param_log
        online["goal_at"] = goal_log
        online["garbage_at"] = garbage_log
        if odom is not None and odom.last is not None:
            pose = odom.last.pose.pose
            q = pose.orientation
            online["final_pose"] = [pose.position.x, pose.position.y,
                                    math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))]
        online["path_tracking"] = path_tracking(online, sim_t)
        online["controller"] = {k: ctrl_vals.get(k) for k in (
            "plan_seq", "plan_updates_received", "plan_updates_applied", "plan_updates_late", "plan_updates_refused",
            "last_update_refusal", "plans_taken")}
        online["planner"] = planner_vals
    bad_exit = {k: v for k, v in codes.items() if v not in (0, None)}
    if ok and bad_exit:
        ok, reason = False, f"node {next(iter(bad_exit))} exited with code {next(iter(bad_exit.values()))} at shutdown"
    return WalkResult(label, ok, reason, run_dir, bag_path, time.monotonic() - t_wall0, sim_t, params, state,
                      ctrl_vals, codes, eff, actual, actual_error, online, phases)


def path_tracking(online: dict[str, Any], t_end: float) -> dict[str, Any]:
    """summary.json's path-tracking figures of an online walk: the final pose (odom) against the
    last goal (position [m], heading [deg]) and against the end of the integrated /cmd_vel
    schedule (from the origin; the walk starts ~1.5 s after the first command, so this is a
    comparison with the ideal, not a tracking error of the controller)."""
    from heeltoe_sim.path_tracking import integrate_cmd_vel, pose_error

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
    from heeltoe_sim.metrics import analyse_walk

    analysis = analyse_walk(result.bag, result.effective.get("planner"))
    return analysis.metrics, analysis


def parse_cmd_vel(text: str) -> tuple[float, float, float, float]:
    """``T:VX,VY,WZ`` -> (t, v_x, v_y, ω_z) [s, m/s, m/s, rad/s], finite, t >= 0."""
    tt, _, rest = text.partition(":")
    try:
        vals = (float(tt), *(float(v) for v in rest.split(",")))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--cmd-vel {text!r}: expected T:VX,VY,WZ numbers") from None
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals) or vals[0] < 0.0:
        raise argparse.ArgumentTypeError(f"--cmd-vel {text!r}: expected T >= 0 and three finite numbers VX,VY,WZ")
    return vals[0], vals[1], vals[2], vals[3]


def parse_param_at(text: str) -> tuple[float, str, str, Any]:
    """``T:node.name:=value`` -> (t, node key, name, value)."""
    tt, _, rest = text.partition(":")
    try:
        t = float(tt)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--param-at {text!r}: expected T:node.name:=value") from None
    if not (math.isfinite(t) and t >= 0.0) or ":=" not in rest or "." not in rest.split(":=", 1)[0]:
        raise argparse.ArgumentTypeError(f"--param-at {text!r}: expected T >= 0 and node.name:=value")
    key, value = rest.split(":=", 1)
    node, name = key.split(".", 1)
    if node not in ALIASES:
        raise argparse.ArgumentTypeError(f"--param-at: unknown node '{node}' (one of {sorted(set(ALIASES))})")
    return t, ALIASES[node], name, parse_value(value)


def parse_sim_time(flag: str, text: str, value: str, form: str, bound: str) -> float:
    """``value`` -> a sim time [s], finite and >= 0; else an error naming ``flag``, the whole
    ``text``, the expected ``form`` (not a number) or ``bound`` (out of range)."""
    try:
        t = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{flag} {text!r}: expected {form}") from None
    if not (math.isfinite(t) and t >= 0.0):
        raise argparse.ArgumentTypeError(f"{flag} {text!r}: expected {bound}")
    return t


def parse_goal_at(text: str) -> tuple[float, float, float, float]:
    """``T:X,Y,YAW`` -> (t, x, y, yaw), finite, t >= 0."""
    tt, _, rest = text.partition(":")
    t = parse_sim_time("--goal-at", text, tt, "T:X,Y,YAW", "T >= 0")
    return (t, *parse_goal(rest))


def publish_garbage(cmd_pub: Any, goal_pub: Any, sim_t: float) -> tuple[int, int]:
    """Publish every malformed command of :mod:`heeltoe_sim.bad_commands` (each must be dropped
    and counted by the planner); returns (commands, goals) published."""
    from geometry_msgs.msg import PoseStamped, TwistStamped

    from heeltoe_msgs_py import contract as c
    from heeltoe_msgs_py.conversions import sec_to_stamp
    from heeltoe_sim.bad_commands import BAD_CMD_VELS, BAD_GOALS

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


def parse_garbage_at(text: str) -> float:
    """``T`` -> t [s], finite, >= 0."""
    return parse_sim_time("--garbage-at", text, text, "a time T [s]", "a finite T >= 0")


def parse_goal(text: str) -> tuple[float, float, float]:
    """``X,Y,YAW`` -> (x, y, yaw) [m, m, rad], finite."""
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--goal {text!r}: expected X,Y,YAW numbers") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"--goal {text!r}: expected three finite numbers X,Y,YAW")
    return vals[0], vals[1], vals[2]


def main(argv: list[str] | None = None) -> int:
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
                    help="publish a set of malformed /cmd_vel and /goal_pose messages (heeltoe_sim.bad_commands) at "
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
    args = ap.parse_args(argv)

    params = parse_params(args.param)
    if args.push and len(args.push) > 10:
        raise SystemExit("--push: at most 10 pushes (they are published up front on a depth-10 topic)")
    if args.steps is not None:
        params["planner"]["n_steps"] = args.steps
    if args.profile:
        for key, prof in load_profile(args.profile).items():  # explicit --param wins
            params[key] = {**prof, **params.get(key, {})}
    unknown = unknown_parameters(params)
    if unknown:  # refused before anything starts: one line, exit code 2
        print(unknown, file=sys.stderr)
        return 2
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = (args.out / stamp).resolve()
    n = 1
    while run_dir.exists():
        run_dir = (args.out / f"{stamp}-{n}").resolve()
        n += 1
    run_dir.mkdir(parents=True)
    latest = args.out / "latest"
    try:
        if latest.is_symlink() or latest.exists():
            latest.unlink()
        latest.symlink_to(run_dir.name)
    except OSError:
        pass

    from heeltoe_msgs_py.environment import apply_localhost_env, claim_domain_id, reserve_domain_id

    if os.environ.get("HEELTOE_DOMAIN_ID"):  # chosen by hand (or the test run's own): claimed, not reserved
        domain_id = int(os.environ["HEELTOE_DOMAIN_ID"])
        claim_domain_id(domain_id)
    else:
        domain_id = reserve_domain_id()
    apply_localhost_env(domain_id=domain_id)
    from heeltoe_msgs_py.harness_node import GraphProbe
    from heeltoe_msgs_py.recorder_node import use_rclpy_decoder

    use_rclpy_decoder()  # the metrics and the GIF read the bags with rclpy's (faster) deserialiser

    # Ctrl-C / SIGTERM: stop cleanly through the normal path (ProcessGroup.stop_all in finally)
    def _interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _interrupt)
    probe = GraphProbe("heeltoe_walk")
    record = not args.no_record
    results: dict[str, WalkResult] = {}
    code = 1
    try:
        main_res = run_walk(args, probe, domain_id, run_dir, "heel-toe", params, record)
        results["heel_toe"] = main_res
        if record and not args.no_compare and args.goal is None and not (args.cmd_vel or args.param_at or args.goal_at):
            eff_ctrl = load_yaml_params(NODES["controller"][2], NODES["controller"][1])
            eff_ctrl.update(params.get("controller", {}))
            feedback = bool(eff_ctrl.get("zmp_feedback", True))
            # the side-by-side walks: the other ZMP-feedback setting and the flat-foot baseline
            variants = {
                ("zmp_feedback_on" if not feedback else "no_zmp_feedback"): {"controller": {"zmp_feedback": not feedback}},
                "flat_foot": {"planner": {"heel_toe": False}},
            }
            if args.profile != "thesis":  # the thesis' own model (config/thesis.yaml), side by side
                variants["thesis_pure"] = load_profile("thesis")
            for name, extra in variants.items():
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

    summary: dict[str, Any] = {"run_dir": str(run_dir), "domain_id": domain_id, "versions": versions(), "walks": {}}
    metrics: dict[str, dict[str, Any]] = {}
    analyses: dict[str, Any] = {}
    for name, res in results.items():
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
            if res.bag is not None and res.bag.exists():
                try:  # every walk of the session against its own plan (heeltoe_sim.walk_segments)
                    from heeltoe_sim.walk_segments import segment_metrics, summarise_segments

                    segs = segment_metrics(res.bag, res.effective.get("planner"))
                    res.online["walks"] = summarise_segments(segs)
                    res.online["walk_segments"] = [
                        {"walk_start_s": sg["walk_start_s"], "plan_seq": sg["plan_seq"],
                         **{k: sg["metrics"].get(k) for k in ("zmp_rms_x_mm", "zmp_rms_y_mm", "zmp_inside_fraction",
                                                               "foot_pitch_max_error_deg", "fell")}}
                        for sg in segs]
                except Exception as err:  # noqa: BLE001 - recorded; the walk's outcome stands
                    res.online["walks"] = {"error": repr(err)}
        summary["walks"][name] = entry
    main_name = "heel_toe"
    if main_name in results:
        summary["ok"] = results[main_name].ok
        summary["reason"] = results[main_name].reason
        summary["metrics"] = metrics.get(main_name, {})
        summary["real_time_factor"] = results[main_name].sim_s / results[main_name].wall_s if results[main_name].wall_s else None
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if record and not args.no_report and main_name in results and (main_bag := results[main_name].bag) \
            and main_bag.exists():
        t_report = time.monotonic()
        try:
            if not args.no_gif:
                from heeltoe_sim.render import render_gif

                main_data = analyses[main_name].data if analyses.get(main_name) is not None else main_bag
                render_gif(main_data, run_dir / "walk.gif")
            from heeltoe_sim.report import write_report

            comps = {k: v for k, v in metrics.items() if k != main_name} or None
            report = write_report(run_dir, metrics.get(main_name, {}), comps, main_bag, summary,
                                  analysis=analyses.get(main_name), render=not args.no_gif)
            print(f"report: {report}")
            if not args.quiet:
                print(f"[report] GIF and report.html written in {time.monotonic() - t_report:.1f} s")
        except Exception as err:  # noqa: BLE001
            print(f"report failed: {err!r}", file=sys.stderr)
    print(f"run: {run_dir}")
    if main_name in results:
        res = results[main_name]
        print(("walk succeeded: " if res.ok else "walk FAILED: ") + res.reason)
    return code


if __name__ == "__main__":
    sys.exit(main())
