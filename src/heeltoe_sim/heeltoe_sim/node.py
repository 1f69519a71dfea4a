"""ROS 2 node ``heeltoe_sim``: the PyBullet world (:mod:`heeltoe_sim.backend`) on the ROS graph.

Publishes, every control tick ``t_k`` and in this order, all stamped ``t_k`` (sim time):
``/clock``, ``/heeltoe_sim/odom``, ``/imu/data``, ``/l_ankle_ft/wrench``, ``/r_ankle_ft/wrench``,
and ``/joint_states`` LAST (it is what the controller answers).  ``/diagnostics`` at 1 Hz (wall)
and on change.  Subscribes ``/joint_commands`` (JointState: positions + optional velocities)
and ``/heeltoe_sim/push`` (WrenchStamped: a force on base_link's COM for ``push_duration``;
its components in ``header.frame_id`` = ``odom`` (or empty) or ``base_link``, the latter rotated
by the trunk orientation at the tick it starts; the torque is ignored).  A push is applied from
the first control tick ``t_k >= header.stamp`` on (from that tick's first physics step), so a
push stamped in the future is scheduled for that sim time, tick-exact whenever it arrives before
it (a stamp on the tick grid starts exactly there); stamp zero or in the past = the next tick (a
scheduled push received after its tick is applied at once and counted as ``late_pushes``); a
stamp more than ``MAX_PUSH_LEAD`` (1 h) ahead of sim time is taken as wall-clock stamped and
applied at once.  Two pushes starting at the same tick: the later-received one replaces the
other.  A reset drops the pushes still pending.  Serves ``/heeltoe_sim/reset``
(std_srvs/Trigger: a fresh world at t = 0, stand pose; in lockstep with a controller answering,
the new episode waits for the controller from its first tick).

Timing protocol
---------------
*lockstep* (default): after publishing tick ``t_k`` the sim waits for a ``/joint_commands``
message with ``header.stamp == t_k`` of its episode (older stamps and other episodes' commands
are ignored and counted as stale), applies it and steps one control period; while it waits it
re-sends the identical observation of ``t_k`` every ``lockstep_resend_interval`` (wall), so a
lost message of either side costs one interval, not ``lockstep_timeout``. ``/joint_states``
carries the episode in ``header.frame_id`` (the protocol: :mod:`heeltoe_msgs_py.lockstep`).
While no node publishes ``/joint_commands`` it does not wait: it free-runs, paced to
``real_time_factor`` against the wall clock, holding the last valid command (the stand pose
before any). Once a publisher exists (and our ``/joint_states`` writer has matched a reader, so
that the tick reaches the controller) it waits; a command that does not come within
``lockstep_timeout`` (wall) is counted, the last valid command is held and the tick stepped
anyway ("controller silent: holding last command"); a controller that disappears from the graph
(its DDS participant's lease expired, for a killed process) is reported as gone and its last
valid command held -- both in ``/diagnostics`` (``holding``, ``controller``) and in the log (a
warning when it goes silent, a reminder at most every 5 s while it stays silent, one when it is
gone). The stream is then a pure function of the commands: two identical runs give bit-identical
``/joint_states``.

*real time* (``lockstep:=false``): physics paced to ``real_time_factor``; the latest valid
command is applied at each tick; the achieved factor is in ``/diagnostics``.

A command with unknown, missing or duplicated joint names, wrong lengths or NaN/inf is refused
and counted (``refused_commands``), never applied.

Threads: the stepping loop runs in its own thread; the executor (main thread, spun by
:func:`heeltoe_msgs_py.base_node.run_node`) receives commands, pushes and reset requests and
hands them over under one condition variable.  The node is its own clock source, so it never
reads its ROS clock: pacing and timeouts use ``time.monotonic``.
"""

from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass, replace
from typing import cast

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from heeltoe_msgs_py import diagnostics as dg
from heeltoe_msgs_py.base_node import (
    DIAG_ERROR,
    DIAG_OK,
    DIAG_WARN,
    bool_descriptor,
    check_parameter_overrides,
    check_range,
    enforce_parameter_types,
    float_descriptor,
    main_wrapper,
    make_diagnostics,
    qos_profile,
    string_descriptor,
)
from heeltoe_msgs_py.contract import (
    FRAME_BASE,
    FRAME_ODOM,
    JOINT_NAMES,
    NODE_SIM,
    SERVICE_RESET,
    TOPIC_CLOCK,
    TOPIC_DIAGNOSTICS,
    TOPIC_IMU,
    TOPIC_JOINT_COMMANDS,
    TOPIC_JOINT_STATES,
    TOPIC_L_ANKLE_FT,
    TOPIC_ODOM,
    TOPIC_PUSH,
    TOPIC_R_ANKLE_FT,
)
from heeltoe_msgs_py.conversions import (
    MessageError,
    arrays_to_imu,
    arrays_to_joint_state,
    arrays_to_odometry,
    arrays_to_wrench,
    joint_state_to_arrays,
    rotation_matrix_from_quat,
    sec_to_stamp,
    wrench_to_arrays,
)
from heeltoe_msgs_py.lockstep import LOCKSTEP_TIMEOUT, RESEND_INTERVAL, Action, SimLockstep, parse_episode
from heeltoe_msgs_py.parameter_names import declared_names
from heeltoe_msgs_py.robot import default_robot_config_path, load_robot, stand_pose
from heeltoe_msgs_py.types import JointCommand, Observation
from heeltoe_sim import realism_params
from heeltoe_sim.backend import PyBulletBackend, SimError, check_rates
from heeltoe_sim.engines import make_backend
from heeltoe_sim.realism import RealismError, SensorPipeline, true_robot

# parameter ranges
RANGES: dict[str, tuple[float, float]] = {
    "physics_rate_hz": (10.0, 20000.0),
    "control_rate_hz": (1.0, 2000.0),
    "real_time_factor": (0.01, 100.0),
    "push_duration": (0.001, 10.0),
    "stand_height": (0.3, 0.7),
    "lockstep_timeout": (0.01, 60.0),
    "lockstep_resend_interval": (0.005, 60.0),
}
REBUILD_PARAMS = ("physics_rate_hz", "control_rate_hz", "stand_height")
DIAG_PERIOD = 1.0  # [s] wall
GRAPH_POLL = 0.05  # [s] wall: how often the publisher count of /joint_commands is re-read
WAIT_SLICE = 0.1  # [s] wall: the lockstep wait wakes this often to re-check the graph
RESYNC_LAG = 0.25  # [s] wall: a pacer that falls behind by more re-anchors instead of bursting
MAX_PUSH_LEAD = 3600.0  # [s] a push stamped further ahead of sim time is taken as wall-clock stamped: now


@dataclass(frozen=True)
class SimSettings:
    physics_rate_hz: float
    control_rate_hz: float
    lockstep: bool
    real_time_factor: float
    push_duration: float
    stand_height: float
    lockstep_timeout: float
    lockstep_resend_interval: float = RESEND_INTERVAL


def stamp_ns(stamp: object) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (exact, for stamp matching)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)  # type: ignore[attr-defined]


class _Pacer:
    """Sleeps so that sim time advances at ``factor`` x the wall clock (interruptible)."""

    def __init__(self, stop: threading.Event) -> None:
        self._stop = stop
        self._anchor: tuple[float, float, float] | None = None  # (wall, sim, factor)

    def reset(self) -> None:
        self._anchor = None

    def wait_until(self, t_sim: float, factor: float) -> None:
        now = time.monotonic()
        if self._anchor is None or self._anchor[2] != factor:
            self._anchor = (now, t_sim, factor)
            return
        wall0, sim0, _ = self._anchor
        target = wall0 + (t_sim - sim0) / factor
        if target > now:
            self._stop.wait(target - now)
        elif now - target > RESYNC_LAG:
            self._anchor = (now, t_sim, factor)


class SimNode(Node):
    """The ``heeltoe_sim`` node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_SIM)
        self._declare_parameters()
        check_parameter_overrides(self)  # an undeclared name: the node exits 2 before it builds the world
        self._set_up()

    def _declare_parameters(self) -> None:
        """Declare every sim parameter (also run by :func:`parameter_names`, on a recorder)."""
        d = self.declare_parameter
        d("physics_rate_hz", 1000.0, float_descriptor(
            "physics rate [Hz]; physics_rate_hz / control_rate_hz must be an integer; applied at the next reset",
            *RANGES["physics_rate_hz"]))
        d("control_rate_hz", 200.0, float_descriptor(
            "control tick rate [Hz] (set it to the controller's rate_hz); applied at the next reset",
            *RANGES["control_rate_hz"]))
        d("lockstep", True, bool_descriptor(
            "true: step each tick only after the controller's command for it arrived (deterministic); "
            "false: real time"))
        d("real_time_factor", 1.0, float_descriptor(
            "sim seconds per wall second in real-time mode (and while no controller is there)",
            *RANGES["real_time_factor"]))
        d("gui", False, bool_descriptor("open the PyBullet GUI (needs a display)", read_only=True))
        d("push_duration", 0.1, float_descriptor("duration of a /heeltoe_sim/push [s]", *RANGES["push_duration"]))
        d("stand_height", 0.55, float_descriptor(
            "base_link height of the stand pose at reset [m]; applied at the next reset", *RANGES["stand_height"]))
        d("lockstep_timeout", LOCKSTEP_TIMEOUT, float_descriptor(
            "lockstep: wall time to wait for the tick's command before holding the last one [s]",
            *RANGES["lockstep_timeout"]))
        d("lockstep_resend_interval", RESEND_INTERVAL, float_descriptor(
            "lockstep: wall time after which an unanswered tick's observation is published again [s]",
            *RANGES["lockstep_resend_interval"]))
        d("robot_config", str(default_robot_config_path()), string_descriptor(
            "robot description YAML (config/robot.yaml)", read_only=True))
        # sensor models, model mismatch, engine (their defaults depend on the robot: its friction)
        realism_params.declare(self, load_robot(self.get_parameter("robot_config").value))

    def _set_up(self) -> None:
        """The rest of the start-up: the robot, the world, topics, the stepping thread."""
        self._robot = load_robot(self.get_parameter("robot_config").value)
        try:
            self._realism = realism_params.read(self, self._robot)
        except RealismError as bad:
            raise SimError(str(bad)) from bad
        self._settings = self._read_settings()
        err = self._check_settings(self._settings)
        if err:
            raise SimError(err)
        self._pending_rebuild = False

        self._pub_clock = self.create_publisher(Clock, TOPIC_CLOCK.name, qos_profile(TOPIC_CLOCK))
        self._pub_odom = self.create_publisher(Odometry, TOPIC_ODOM.name, qos_profile(TOPIC_ODOM))
        self._pub_imu = self.create_publisher(Imu, TOPIC_IMU.name, qos_profile(TOPIC_IMU))
        self._pub_ft = {
            "l_": self.create_publisher(WrenchStamped, TOPIC_L_ANKLE_FT.name, qos_profile(TOPIC_L_ANKLE_FT)),
            "r_": self.create_publisher(WrenchStamped, TOPIC_R_ANKLE_FT.name, qos_profile(TOPIC_R_ANKLE_FT)),
        }
        # the contract gives both F/T topics a frame_id (TopicSpec.frame_id is optional in general)
        self._ft_frames = {"l_": cast(str, TOPIC_L_ANKLE_FT.frame_id), "r_": cast(str, TOPIC_R_ANKLE_FT.frame_id)}
        self._pub_js = self.create_publisher(JointState, TOPIC_JOINT_STATES.name, qos_profile(TOPIC_JOINT_STATES))
        self._pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS.name, qos_profile(TOPIC_DIAGNOSTICS))

        # hand-over between the executor thread and the stepping thread
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._awaiting_ns = -1  # stamp of the tick the loop waits a command for
        self._cmd_for_tick: JointCommand | None = None
        self._latest_cmd: JointCommand | None = None  # real-time mode: newest valid command
        self._latest_cmd_ns = -1  # its stamp: an older-stamped command never replaces it (this episode)
        self._last_cmd_wall = -math.inf
        self._pushes: list[tuple[int, np.ndarray, str]] = []  # (due stamp [ns], force, frame), by arrival
        self._reset_requested = False
        self._reset_done = threading.Event()
        # counters (written under _cond or by the loop thread only)
        self._ticks = 0
        self._refused = 0
        self._last_refusal = ""
        self._stale = 0
        self._timeouts = 0
        self._push_count = 0
        self._late_pushes = 0  # scheduled (stamp > 0) but received after their tick had been stepped
        self._refused_pushes = 0
        self._prev_tick_ns = -1  # stamp of the last stepped tick of this episode
        self._resets = 0
        self._controller = dg.CONTROLLER_ABSENT  # absent | present | gone (/diagnostics "controller")
        self._silent = False
        self._commanded = False  # a command was applied since the last reset
        self._graph_checked = -math.inf
        self._n_cmd_publishers = 0
        self._diag_key: tuple[object, ...] | None = None
        self._diag_wall = -math.inf
        self._rtf_window = (time.monotonic(), 0.0)
        self._achieved_rtf = float("nan")
        self._pacer = _Pacer(self._stop)
        # the lockstep protocol's sim side: episode tag, re-send schedule (heeltoe_msgs_py.lockstep)
        self._lock = SimLockstep(nonce=int.from_bytes(os.urandom(4), "little"))
        self._tick_msgs: list[tuple[object, object]] = []  # (publisher, message) of the current tick

        self._backend = self._make_backend(self._settings)
        self._sensors = SensorPipeline(self._realism.sensors, self._backend.control_period)
        self._obs: Observation = self._sensors.reset(self._backend.reset())

        self.create_subscription(JointState, TOPIC_JOINT_COMMANDS.name, self._on_command, qos_profile(TOPIC_JOINT_COMMANDS))
        self.create_subscription(WrenchStamped, TOPIC_PUSH.name, self._on_push, qos_profile(TOPIC_PUSH))
        self.create_service(Trigger, SERVICE_RESET, self._on_reset)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        enforce_parameter_types(self)

        self._thread = threading.Thread(target=self._loop, name="heeltoe-sim-loop", daemon=True)
        self._thread.start()
        s = self._settings
        self.get_logger().info(
            f"sim ready: {s.physics_rate_hz:g} Hz physics, {s.control_rate_hz:g} Hz ticks, "
            f"{'lockstep' if s.lockstep else f'real time x{s.real_time_factor:g}'}, robot {self._robot.source}"
        )

    # ---- parameters ---------------------------------------------------------------------------
    def _read_settings(self) -> SimSettings:
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        return SimSettings(
            physics_rate_hz=float(g("physics_rate_hz")),
            control_rate_hz=float(g("control_rate_hz")),
            lockstep=bool(g("lockstep")),
            real_time_factor=float(g("real_time_factor")),
            push_duration=float(g("push_duration")),
            stand_height=float(g("stand_height")),
            lockstep_timeout=float(g("lockstep_timeout")),
            lockstep_resend_interval=float(g("lockstep_resend_interval")),
        )

    def _check_settings(self, s: SimSettings) -> str | None:
        for name, (lo, hi) in RANGES.items():
            reason = check_range(name, getattr(s, name), lo, hi)
            if reason:
                return reason
        try:
            check_rates(s.physics_rate_hz, s.control_rate_hz)
        except SimError as err:
            return str(err)
        try:
            stand_pose(self._robot, s.stand_height)
        except ValueError as err:
            return f"stand_height = {s.stand_height}: {err}"
        return None

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Ranges, the integer rate ratio and the stand height's reach, on the candidate set."""
        values: dict[str, object] = {}
        for prm in params:
            if prm.name in RANGES:
                if prm.type_ not in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER):
                    return SetParametersResult(successful=False, reason=f"{prm.name} = {prm.value!r} must be a number")
                values[prm.name] = float(prm.value)
            elif prm.name == "lockstep":
                if prm.type_ != Parameter.Type.BOOL:
                    return SetParametersResult(successful=False, reason=f"lockstep = {prm.value!r} must be a bool")
                values[prm.name] = bool(prm.value)
        reason = self._check_settings(replace(self._settings, **values))  # type: ignore[arg-type]
        reason = reason or realism_params.check(self, self._robot, params)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply_parameters(self, params: list[Parameter]) -> None:
        new = self._read_settings()
        with self._cond:
            rebuild = any(getattr(new, n) != getattr(self._settings, n) for n in REBUILD_PARAMS)
            self._settings = new
            self._pending_rebuild = self._pending_rebuild or rebuild
            self._cond.notify_all()
        if rebuild:
            self.get_logger().info("physics/control rate or stand height changed: applied at the next reset")
        if any(p.name in realism_params.NAMES for p in params):
            self.get_logger().info("engine, sensor or model-mismatch parameters changed: applied at the next reset")

    def _make_backend(self, s: SimSettings) -> PyBulletBackend:
        r = self._realism
        return make_backend(
            r.engine,
            true_robot(self._robot, r.mismatch),
            contact_stiffness=r.mismatch.contact_stiffness,
            contact_damping=r.mismatch.contact_damping,
            physics_rate_hz=s.physics_rate_hz,
            control_rate_hz=s.control_rate_hz,
            gui=bool(self.get_parameter("gui").value),
            stand_height=s.stand_height,
            push_duration=s.push_duration,
        )

    # ---- executor-thread callbacks -------------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        try:
            sample = joint_state_to_arrays(msg, JOINT_NAMES)
            vel = sample.velocity if sample.velocity is not None else np.zeros(len(JOINT_NAMES))
            cmd = self._backend.validate_command(JointCommand(sample.position, vel))
        except (MessageError, SimError) as err:
            with self._cond:
                self._refused += 1
                self._last_refusal = str(err)
                self._cond.notify_all()
            self.get_logger().warning(f"refused /joint_commands: {err}", throttle_duration_sec=1.0)
            return
        ns = stamp_ns(msg.header.stamp)
        tag = parse_episode(msg.header.frame_id)
        with self._cond:
            if tag is not None and tag != self._lock.episode:
                self._stale += 1  # answers an observation of another episode (before a reset)
                return
            if ns != self._awaiting_ns and (ns < self._latest_cmd_ns or ns > self._awaiting_ns):
                # older than the newest command of this episode (e.g. stamped 0, or late), or for a
                # tick not observed yet (in flight from before a reset): it must not override
                # the current command -- dropped and counted
                self._stale += 1
                return
            self._latest_cmd = cmd
            self._latest_cmd_ns = ns
            self._last_cmd_wall = time.monotonic()
            if ns == self._awaiting_ns:
                self._cmd_for_tick = cmd
                self._cond.notify_all()
            elif ns < self._awaiting_ns and self._settings.lockstep:
                self._stale += 1

    def _on_push(self, msg: WrenchStamped) -> None:
        frame = msg.header.frame_id
        try:
            w = wrench_to_arrays(msg)
            if frame not in ("", FRAME_ODOM, FRAME_BASE):
                raise MessageError(f"push frame_id '{frame}' must be '{FRAME_ODOM}', '{FRAME_BASE}' or empty")
        except MessageError as err:
            with self._cond:
                self._refused_pushes += 1
            self.get_logger().warning(f"refused /heeltoe_sim/push: {err}")
            return
        ns = stamp_ns(msg.header.stamp)
        with self._cond:
            if ns > self._awaiting_ns + int(MAX_PUSH_LEAD * 1e9):
                self.get_logger().warning(
                    f"/heeltoe_sim/push stamped {ns * 1e-9:.3f} s, more than {MAX_PUSH_LEAD:g} s after sim time "
                    f"{self._awaiting_ns * 1e-9:.3f} s (a wall-clock stamp?): applied now")
                ns = 0
            self._pushes.append((ns, w.force, frame))
            self._cond.notify_all()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset_done.clear()
        with self._cond:
            self._reset_requested = True
            self._cond.notify_all()
        ok = self._reset_done.wait(timeout=10.0)
        response.success = bool(ok)
        if not ok:
            response.message = "reset did not complete within 10 s"
        elif (self._settings.lockstep and self._controller == dg.CONTROLLER_PRESENT and not self._silent
              and self._controller_reachable()):
            response.message = "world reset: t = 0, stand pose; lockstep with the controller from the first tick"
        else:
            response.message = f"world reset: t = 0, stand pose; controller {self._controller}: free-running until one answers"
        return response

    # ---- the stepping loop (own thread) ------------------------------------------------------------
    def _loop(self) -> None:
        try:
            while not self._stop.is_set():
                self._tick_once()
        except Exception as err:  # noqa: BLE001 - a dying context during shutdown lands here too
            if not self._stop.is_set() and self.context.ok():
                import traceback

                traceback.print_exc()
                self.get_logger().error(f"stepping loop stopped: {err!r}")
                try:
                    arr = make_diagnostics(self, DIAG_ERROR, f"stepping loop stopped: {err!r}", {"ticks": self._ticks})
                    self._pub_diag.publish(arr)
                except Exception:  # noqa: BLE001
                    pass

    def _tick_once(self) -> None:
        with self._cond:
            do_reset = self._reset_requested
        if do_reset:
            self._do_reset()
        obs = self._obs
        stamp = sec_to_stamp(obs.t)
        # Decide before publishing whether this tick waits for the controller: only if it has a
        # /joint_commands publisher AND our /joint_states writer has matched a reader, so the
        # tick we are about to publish reaches it (reliable QoS) and can be answered.
        wait = self._settings.lockstep and self._controller_reachable()
        with self._cond:
            self._awaiting_ns = stamp_ns(stamp)
            self._cmd_for_tick = None
        self._publish(obs, stamp)
        self._lock.begin(stamp_ns(stamp), time.monotonic())
        self._maybe_diagnostics(obs)
        cmd = self._choose_command(obs, wait)
        with self._cond:
            if self._reset_requested or self._stop.is_set():
                return
            # due: stamped at or before this tick (zero or past = now); the rest waits for its tick
            tick_ns = self._awaiting_ns
            pushes = [ps for ps in self._pushes if ps[0] <= tick_ns]
            self._pushes = [ps for ps in self._pushes if ps[0] > tick_ns]
        for due_ns, force, frame in pushes:
            if 0 < due_ns <= self._prev_tick_ns:
                self._late_pushes += 1
                self.get_logger().warning(
                    f"/heeltoe_sim/push for t = {due_ns * 1e-9:.3f} s arrived late: applied at t = {obs.t:.3f} s")
            if frame == FRAME_BASE:
                force = rotation_matrix_from_quat(obs.base_orientation) @ force
            self._backend.push(force, self._settings.push_duration)
            self._push_count += 1
        self._prev_tick_ns = tick_ns
        self._obs = self._sensors.apply(self._backend.step(cmd))
        self._commanded = self._commanded or cmd is not None
        self._ticks += 1

    def _do_reset(self) -> None:
        with self._cond:
            rebuild, self._pending_rebuild = self._pending_rebuild, False
            settings = self._settings
            self._reset_requested = False
            self._cmd_for_tick = None
            self._latest_cmd = None
            self._latest_cmd_ns = -1  # a new episode: its commands restart from t = 0
            self._awaiting_ns = -1  # until its first tick: every command in flight is the old episode's
            self._pushes = []
            self._lock.reset()  # a new episode tag: the old episode's commands are stale
        realism = realism_params.read(self, self._robot)  # validated when set
        if realism.engine != self._realism.engine or realism.mismatch != self._realism.mismatch:
            rebuild = True
        self._realism = realism
        if rebuild:
            self._backend.close()
            self._backend = self._make_backend(settings)
        self._sensors = SensorPipeline(realism.sensors, self._backend.control_period)
        self._obs = self._sensors.reset(self._backend.reset())
        self._prev_tick_ns = -1
        self._commanded = False
        self._resets += 1
        self._pacer.reset()
        self._graph_checked = -math.inf  # re-count the controller for the new episode's first tick
        self._reset_done.set()

    def _command_publishers(self) -> int:
        now = time.monotonic()
        if now - self._graph_checked >= GRAPH_POLL:
            self._n_cmd_publishers = self.count_publishers(TOPIC_JOINT_COMMANDS.name)
            self._graph_checked = now
        return self._n_cmd_publishers

    def _controller_reachable(self) -> bool:
        return self._command_publishers() > 0 and self._pub_js.get_subscription_count() > 0

    def _note_controller(self, present: bool) -> None:
        if present:
            if self._controller == dg.CONTROLLER_GONE:
                self.get_logger().info("a /joint_commands publisher is back: following the controller again")
            self._controller = dg.CONTROLLER_PRESENT
        elif self._controller == dg.CONTROLLER_PRESENT:
            self._controller = dg.CONTROLLER_GONE
            what = "the last command" if self._commanded else "the stand pose"
            self.get_logger().warning(f"controller gone (no /joint_commands publisher left): holding {what}")

    def _choose_command(self, obs: Observation, wait: bool) -> JointCommand | None:
        """The command to step tick ``obs.t`` with (``None``: hold the last valid one)."""
        s = self._settings
        if not s.lockstep:
            self._note_controller(self._command_publishers() > 0)
            self._pacer.wait_until(obs.t, s.real_time_factor)
            with self._cond:
                cmd, self._latest_cmd = self._latest_cmd, None
                silent = time.monotonic() - self._last_cmd_wall > s.lockstep_timeout
            if silent and not self._silent and self._controller == dg.CONTROLLER_PRESENT:
                self.get_logger().warning(
                    f"no /joint_commands for {s.lockstep_timeout:g} s (wall): controller silent, holding the last command")
            self._silent = silent
            return cmd
        if not wait:
            self._note_controller(False)
            self._silent = False
            self._pacer.wait_until(obs.t, s.real_time_factor)
            return None
        self._note_controller(True)
        self._pacer.reset()
        self._lock.timeout = s.lockstep_timeout
        self._lock.resend_interval = s.lockstep_resend_interval
        while True:
            with self._cond:
                if self._cmd_for_tick is not None:
                    cmd, self._cmd_for_tick = self._cmd_for_tick, None
                    self._silent = False
                    return cmd
                if self._reset_requested or self._stop.is_set():
                    return None
                action, left = self._lock.poll(time.monotonic())
                if action is Action.WAIT:
                    self._cond.wait(min(left, WAIT_SLICE))
                    if self._cmd_for_tick is not None:
                        continue
            if action is Action.TIMEOUT:
                break
            if action is Action.RESEND:
                # no answer yet: the same observation again (a lost message of either side)
                self._republish()
                continue
            if self._command_publishers() == 0:  # the controller went away while we waited
                self._note_controller(False)
                return None
            self._maybe_diagnostics(obs)
        self._timeouts += 1
        if not self._silent:
            self.get_logger().warning(
                f"no /joint_commands for t = {obs.t:.3f} s within {s.lockstep_timeout:g} s: holding the last command"
            )
        else:  # still silent: a reminder at most every 5 s (wall), one tick per lockstep_timeout
            self.get_logger().warning(
                f"controller still silent at t = {obs.t:.3f} s ({self._timeouts} lockstep timeouts): holding the last command",
                throttle_duration_sec=5.0)
        self._silent = True
        return None

    # ---- publishing ---------------------------------------------------------------------------
    def _publish(self, obs: Observation, stamp: object) -> None:
        t = obs.t
        js = arrays_to_joint_state(t, obs.q, obs.dq, obs.tau)
        js.header.frame_id = self._lock.episode  # the episode this observation belongs to
        msgs: list[tuple[object, object]] = [
            (self._pub_clock, Clock(clock=stamp)),
            (self._pub_odom, arrays_to_odometry(
                t, obs.base_position, obs.base_orientation, obs.base_linear_velocity, obs.base_angular_velocity)),
            (self._pub_imu, arrays_to_imu(
                t, obs.imu_orientation, obs.imu_angular_velocity, obs.imu_linear_acceleration, FRAME_BASE)),
        ]
        for side, w in (("l_", obs.wrench_l), ("r_", obs.wrench_r)):
            msgs.append((self._pub_ft[side], arrays_to_wrench(t, w.force, w.torque, self._ft_frames[side])))
        msgs.append((self._pub_js, js))  # last: it closes the tick's set
        self._tick_msgs = msgs
        for pub, msg in msgs:
            pub.publish(msg)  # type: ignore[attr-defined]

    def _republish(self) -> None:
        """The current tick's observation again, bit-identical (lockstep re-send)."""
        for pub, msg in self._tick_msgs:
            pub.publish(msg)  # type: ignore[attr-defined]

    def _status(self) -> tuple[int, str]:
        s = self._settings
        mode = "lockstep" if s.lockstep else "real time"
        held = "the last command" if self._commanded else "the stand pose"
        if self._silent and self._controller == dg.CONTROLLER_PRESENT:
            return DIAG_WARN, "controller silent: holding last command"
        if self._controller == dg.CONTROLLER_GONE:
            return DIAG_WARN, f"controller gone: holding last command ({mode})"
        if self._controller == dg.CONTROLLER_ABSENT:
            return DIAG_OK, f"{mode}: no controller yet, free-running at real time x{s.real_time_factor:g}, holding {held}"
        if s.lockstep:
            return DIAG_OK, "lockstep: stepping on the controller's commands"
        return DIAG_OK, f"real time x{s.real_time_factor:g}: applying the latest command"

    def _maybe_diagnostics(self, obs: Observation) -> None:
        now = time.monotonic()
        level, message = self._status()
        with self._cond:
            refused, last_refusal, stale = self._refused, self._last_refusal, self._stale
        key = (level, message, refused, self._timeouts, self._resets, self._push_count, self._late_pushes)
        if key == self._diag_key and now - self._diag_wall < DIAG_PERIOD:
            return
        wall0, sim0 = self._rtf_window
        if now - wall0 > 0.2:
            self._achieved_rtf = (obs.t - sim0) / (now - wall0) if obs.t >= sim0 else float("nan")
            self._rtf_window = (now, obs.t)
        s = self._settings
        values: dict[str, object] = {
            "mode": "lockstep" if s.lockstep else "real_time",
            dg.CONTROLLER: self._controller,
            dg.HOLDING: self._controller != dg.CONTROLLER_PRESENT or self._silent,
            "sim_time": f"{obs.t:.3f}",
            dg.TICKS: self._ticks,
            "achieved_real_time_factor": f"{self._achieved_rtf:.3f}",
            "real_time_factor": s.real_time_factor,
            "refused_commands": refused,
            "last_refusal": last_refusal,
            "stale_commands": stale,
            dg.LOCKSTEP_TIMEOUTS: self._timeouts,
            "lockstep_resends": self._lock.resends,
            "episode": self._lock.episode,
            "pushes": self._push_count,
            "pushes_pending": len(self._pushes),
            dg.LATE_PUSHES: self._late_pushes,
            "refused_pushes": self._refused_pushes,
            "resets": self._resets,
            "physics_rate_hz": self._backend.physics_rate_hz,
            "control_rate_hz": self._backend.control_rate_hz,
            "pending_rebuild": self._pending_rebuild,
            "physics_engine": self._realism.engine,
            "sensors": "ideal" if self._realism.sensors.ideal else "modelled",
        }
        arr = make_diagnostics(self, level, message, values)
        arr.header.stamp = sec_to_stamp(obs.t)
        self._pub_diag.publish(arr)
        self._diag_key = key
        self._diag_wall = now

    # ---- life cycle -----------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the stepping thread and the physics (called by ``run_node`` on shutdown)."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        self._reset_done.set()
        self._thread.join(timeout=1.0)
        if not self._thread.is_alive():
            self._backend.close()


def parameter_names() -> tuple[str, ...]:
    """Every parameter name the sim node has (its declarations, rclpy's and heeltoe's)."""
    return declared_names(SimNode._declare_parameters)


def main() -> None:
    main_wrapper(SimNode)


if __name__ == "__main__":
    main()
