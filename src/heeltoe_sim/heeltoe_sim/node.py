"""ROS 2 node ``heeltoe_sim``: the PyBullet world (:mod:`heeltoe_sim.backend`) on the ROS graph.

Publishes, every control tick ``t_k`` and in this order, all stamped ``t_k`` (sim time):
``/clock``, ``/heeltoe_sim/odom``, ``/imu/data``, ``/l_ankle_ft/wrench``, ``/r_ankle_ft/wrench``,
and ``/joint_states`` LAST (it closes the tick's set; ``frame_id`` = the episode), and
``/diagnostics`` at 1 Hz (wall) and on change.  Subscribes ``/joint_commands`` and
``/heeltoe_sim/push``; serves ``/heeltoe_sim/reset`` (std_srvs/Trigger: a fresh world at t = 0,
stand pose, a new episode; in lockstep with a controller answering, it waits for the controller
from its first tick).  The decisions live in ROS-free cores: the lockstep protocol
(:mod:`heeltoe_msgs_py.lockstep`: wait for the tick's command, re-send the observation, step on
the held command after ``lockstep_timeout``) and which command steps a tick
(:mod:`heeltoe_sim.command_slot`), real-time pacing (:mod:`heeltoe_sim.pacer`), pushes
(:mod:`heeltoe_sim.push_schedule`), the controller's presence (:mod:`heeltoe_sim.controller_presence`),
the diagnostics (:mod:`heeltoe_sim.sim_diagnostics`) and the parameters
(:mod:`heeltoe_sim.sim_parameters`, :mod:`heeltoe_sim.realism_params`).  In lockstep the stream is
a pure function of the commands: two identical runs give bit-identical ``/joint_states``.  A
malformed or invalid command is refused and counted (``refused_commands``), never applied.

Threads: the stepping loop runs in its own thread; the executor (main thread, spun by
:func:`heeltoe_msgs_py.base_node.run_node`) receives commands, pushes and reset requests and
hands them over under one condition variable.  The node is its own clock source, so it never
reads its ROS clock: pacing and timeouts use ``time.monotonic``.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any, cast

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

from heeltoe_model.robot import load_robot
from heeltoe_msgs_py import base_node as bn
from heeltoe_msgs_py import contract as c
from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py.lockstep import SimLockstep, parse_episode, stamp_ns
from heeltoe_msgs_py.parameter_names import declared_defaults, declared_names
from heeltoe_msgs_py.types import JointCommand, Observation
from heeltoe_sim import realism_params
from heeltoe_sim import sim_parameters as sp
from heeltoe_sim.backend import PyBulletBackend, SimError
from heeltoe_sim.command_slot import CommandSlot, LoopPorts, choose_command
from heeltoe_sim.controller_presence import ControllerPresence, Note, PublisherCount
from heeltoe_sim.engines import make_backend
from heeltoe_sim.pacer import Pacer
from heeltoe_sim.push_schedule import PushSchedule, frame_error
from heeltoe_sim.realism import RealismError, SensorPipeline, true_robot
from heeltoe_sim.sim_diagnostics import DiagnosticsClock, diagnostic_values
from heeltoe_sim.sim_parameters import SimSettings

DIAG_LEVELS = {"ok": bn.DIAG_OK, "warn": bn.DIAG_WARN}


class SimNode(Node):
    """The ``heeltoe_sim`` node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(c.NODE_SIM)
        self._declare_parameters()
        bn.check_parameter_overrides(self)  # an undeclared name: the node exits 2 before it builds the world
        self._set_up()

    def _declare_parameters(self) -> None:
        """Declare every sim parameter (also run by :func:`parameter_names`, on a recorder)."""
        sp.declare(self)
        # sensor models, model mismatch, engine (their defaults depend on the robot: its friction)
        realism_params.declare(self, load_robot(self.get_parameter("robot_config").value))

    def _set_up(self) -> None:
        """The rest of the start-up: the robot, the world, topics, the stepping thread."""
        self._robot = load_robot(self.get_parameter("robot_config").value)
        try:
            self._realism = realism_params.read(self, self._robot)
        except RealismError as bad:
            raise SimError(str(bad)) from bad
        self._settings = sp.read(self)
        err = sp.check_settings(self._settings, self._robot)
        if err:
            raise SimError(err)
        self._pending_rebuild = False

        pub = lambda typ, spec: self.create_publisher(typ, spec.name, bn.qos_profile(spec))  # noqa: E731
        # in publication order (conversions.observation_messages): /joint_states last
        self._pubs = (pub(Clock, c.TOPIC_CLOCK), pub(Odometry, c.TOPIC_ODOM), pub(Imu, c.TOPIC_IMU),
                      pub(WrenchStamped, c.TOPIC_L_ANKLE_FT), pub(WrenchStamped, c.TOPIC_R_ANKLE_FT),
                      pub(JointState, c.TOPIC_JOINT_STATES))
        self._pub_js = self._pubs[-1]
        # the contract gives both F/T topics a frame_id (TopicSpec.frame_id is optional in general)
        self._ft_frames = (cast(str, c.TOPIC_L_ANKLE_FT.frame_id), cast(str, c.TOPIC_R_ANKLE_FT.frame_id))
        self._pub_diag = pub(DiagnosticArray, c.TOPIC_DIAGNOSTICS)

        # hand-over between the executor thread and the stepping thread: the command slot, the
        # push schedule and the reset request are read and written under _cond
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._slot = CommandSlot()  # the awaited tick and its command (heeltoe_sim.command_slot)
        self._pushes = PushSchedule()
        self._reset_requested = False
        self._reset_done = threading.Event()
        # written by the loop thread only
        self._ticks = 0
        self._prev_tick_ns = -1  # stamp of the last stepped tick of this episode
        self._resets = 0
        self._presence = ControllerPresence()  # absent | present | gone, silent (/diagnostics "controller")
        self._cmd_publishers = PublisherCount(lambda: self.count_publishers(c.TOPIC_JOINT_COMMANDS.name))
        self._diag = DiagnosticsClock(time.monotonic())
        self._pacer = Pacer(self._stop)
        # the lockstep protocol's sim side: episode tag, re-send schedule (heeltoe_msgs_py.lockstep)
        self._lock = SimLockstep(nonce=int.from_bytes(os.urandom(4), "little"))
        self._tick_msgs: list[tuple[object, object]] = []  # (publisher, message) of the current tick
        self._ports = LoopPorts(self._cond, self._stop, lambda: self._reset_requested, self._cmd_publishers,
                                self._republish, lambda: self._maybe_diagnostics(self._obs), self._say)

        self._backend = self._make_backend(self._settings)
        self._sensors = SensorPipeline(self._realism.sensors, self._backend.control_period)
        self._obs: Observation = self._sensors.reset(self._backend.reset())

        sub = lambda typ, spec, cb: self.create_subscription(typ, spec.name, cb, bn.qos_profile(spec))  # noqa: E731
        sub(JointState, c.TOPIC_JOINT_COMMANDS, self._on_command)
        sub(WrenchStamped, c.TOPIC_PUSH, self._on_push)
        self.create_service(Trigger, c.SERVICE_RESET, self._on_reset)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        bn.enforce_parameter_types(self)

        self._thread = threading.Thread(target=self._loop, name="heeltoe-sim-loop", daemon=True)
        self._thread.start()
        s = self._settings
        self.get_logger().info(
            f"sim ready: {s.physics_rate_hz:g} Hz physics, {s.control_rate_hz:g} Hz ticks, "
            f"{'lockstep' if s.lockstep else f'real time x{s.real_time_factor:g}'}, robot {self._robot.source}"
        )

    # ---- parameters ---------------------------------------------------------------------------
    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Ranges, the integer rate ratio and the stand height's reach, on the candidate set."""
        reason = sp.refusal(self._settings, [(p.name, p.value) for p in params], self._robot)
        reason = reason or realism_params.check(self, self._robot, params)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply_parameters(self, params: list[Parameter]) -> None:
        new = sp.read(self)
        with self._cond:
            rebuild = sp.needs_rebuild(self._settings, new)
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
            r.engine, true_robot(self._robot, r.mismatch), contact_stiffness=r.mismatch.contact_stiffness,
            contact_damping=r.mismatch.contact_damping, physics_rate_hz=s.physics_rate_hz,
            control_rate_hz=s.control_rate_hz, gui=bool(self.get_parameter("gui").value),
            stand_height=s.stand_height, push_duration=s.push_duration,
        )

    # ---- executor-thread callbacks -------------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        try:
            sample = cv.joint_state_to_arrays(msg, c.JOINT_NAMES)
            vel = sample.velocity if sample.velocity is not None else np.zeros(len(c.JOINT_NAMES))
            cmd = self._backend.validate_command(JointCommand(sample.position, vel))
        except (cv.MessageError, SimError) as err:
            with self._cond:
                self._slot.refuse(str(err))
                self._cond.notify_all()
            self.get_logger().warning(f"refused /joint_commands: {err}", throttle_duration_sec=1.0)
            return
        ns = stamp_ns(msg.header.stamp)
        tag = parse_episode(msg.header.frame_id)
        with self._cond:
            if self._slot.offer(ns, tag, self._lock.episode, cmd, self._settings.lockstep):
                self._cond.notify_all()

    def _on_push(self, msg: WrenchStamped) -> None:
        try:
            w = cv.wrench_to_arrays(msg)
            why = frame_error(msg.header.frame_id)
            if why:
                raise cv.MessageError(why)
        except cv.MessageError as err:
            with self._cond:
                self._pushes.refused += 1
            self.get_logger().warning(f"refused /heeltoe_sim/push: {err}")
            return
        ns = stamp_ns(msg.header.stamp)
        with self._cond:
            warning = self._pushes.add(ns, w.force, msg.header.frame_id, self._slot.awaiting_ns)
            if warning:
                self.get_logger().warning(warning)
            self._cond.notify_all()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset_done.clear()
        with self._cond:
            self._reset_requested = True
            self._cond.notify_all()
        ok = self._reset_done.wait(timeout=10.0)
        response.success = bool(ok)
        response.message = (self._presence.reset_message(self._settings.lockstep, self._controller_reachable) if ok
                            else "reset did not complete within 10 s")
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
                    arr = bn.make_diagnostics(self, bn.DIAG_ERROR, f"stepping loop stopped: {err!r}", {"ticks": self._ticks})
                    self._pub_diag.publish(arr)
                except Exception:  # noqa: BLE001
                    pass

    def _tick_once(self) -> None:
        with self._cond:
            do_reset = self._reset_requested
        if do_reset:
            self._do_reset()
        obs = self._obs
        stamp = cv.sec_to_stamp(obs.t)
        # Decide before publishing whether this tick waits for the controller: only if it has a
        # /joint_commands publisher AND our /joint_states writer has matched a reader, so the
        # tick we are about to publish reaches it (reliable QoS) and can be answered.
        wait = self._settings.lockstep and self._controller_reachable()
        with self._cond:
            self._slot.begin(stamp_ns(stamp))
        self._publish(obs, stamp)
        self._lock.begin(stamp_ns(stamp), time.monotonic())
        self._maybe_diagnostics(obs)
        cmd = choose_command(obs.t, wait, self._settings, self._slot, self._presence, self._pacer, self._lock, self._ports)
        with self._cond:
            if self._reset_requested or self._stop.is_set():
                return
            tick_ns = self._slot.awaiting_ns
            due = self._pushes.take_due(tick_ns)
        for force in self._pushes.forces(due, self._prev_tick_ns, obs.base_orientation, obs.t, self.get_logger().warning):
            self._backend.push(force, self._settings.push_duration)
        self._prev_tick_ns = tick_ns
        self._obs = self._sensors.apply(self._backend.step(cmd))
        self._presence.commanded = self._presence.commanded or cmd is not None
        self._ticks += 1

    def _do_reset(self) -> None:
        with self._cond:
            rebuild, self._pending_rebuild = self._pending_rebuild, False
            settings = self._settings
            self._reset_requested = False
            self._slot.reset()
            self._pushes.pending = []
            self._lock.reset()  # a new episode tag: the old episode's commands are stale
        realism = realism_params.read(self, self._robot)  # validated when set
        rebuild = rebuild or realism.engine != self._realism.engine or realism.mismatch != self._realism.mismatch
        self._realism = realism
        if rebuild:
            self._backend.close()
            self._backend = self._make_backend(settings)
        self._sensors = SensorPipeline(realism.sensors, self._backend.control_period)
        self._obs = self._sensors.reset(self._backend.reset())
        self._prev_tick_ns = -1
        self._presence.commanded = False
        self._resets += 1
        self._pacer.reset()
        self._cmd_publishers.recount()  # re-count the controller for the new episode's first tick
        self._reset_done.set()

    def _controller_reachable(self) -> bool:
        return self._cmd_publishers() > 0 and self._pub_js.get_subscription_count() > 0

    def _say(self, note: Note | None) -> None:
        if note is not None:
            level, text, throttle = note
            log = getattr(self.get_logger(), level)
            log(text) if throttle is None else log(text, throttle_duration_sec=throttle)

    # ---- publishing ---------------------------------------------------------------------------
    def _publish(self, obs: Observation, stamp: object) -> None:
        msgs = cv.observation_messages(obs, stamp, self._lock.episode, self._ft_frames)
        self._tick_msgs = list(zip(self._pubs, msgs, strict=True))
        self._republish()

    def _republish(self) -> None:
        """The current tick's observation (again, bit-identical: the lockstep re-send)."""
        for pub, msg in self._tick_msgs:
            pub.publish(msg)  # type: ignore[attr-defined]

    def _maybe_diagnostics(self, obs: Observation) -> None:
        now = time.monotonic()
        s, presence, slot = self._settings, self._presence, self._slot
        level, message = presence.status(s.lockstep, s.real_time_factor)
        with self._cond:
            refused, last_refusal, stale = slot.refused, slot.last_refusal, slot.stale
        key = (level, message, refused, presence.timeouts, self._resets, self._pushes.applied, self._pushes.late)
        if not self._diag.due(key, now):
            return
        values = diagnostic_values(
            lockstep=s.lockstep, presence=presence, t=obs.t, ticks=self._ticks, achieved_rtf=self._diag.measure(now, obs.t),
            real_time_factor=s.real_time_factor, resends=self._lock.resends, episode=self._lock.episode,
            pushes=self._pushes, resets=self._resets, backend=self._backend, pending_rebuild=self._pending_rebuild,
            realism=self._realism, refused=refused, last_refusal=last_refusal, stale=stale)
        arr = bn.make_diagnostics(self, DIAG_LEVELS[level], message, values)
        arr.header.stamp = cv.sec_to_stamp(obs.t)
        self._pub_diag.publish(arr)
        self._diag.published(key, now)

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


def parameter_defaults() -> dict[str, Any]:
    """Each parameter the sim node declares, with its declared default (the README's table lists them)."""
    return declared_defaults(SimNode._declare_parameters)


def main() -> None:
    bn.main_wrapper(SimNode)


if __name__ == "__main__":
    main()
