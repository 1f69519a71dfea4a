"""ROS 2 node ``heeltoe_sim``: the PyBullet world (:mod:`heeltoe_sim.backend`) on the ROS graph.

Publishes, every control tick ``t_k`` and in this order, all stamped ``t_k`` (sim time):
``/clock``, ``/heeltoe_sim/odom``, ``/imu/data``, ``/l_ankle_ft/wrench``, ``/r_ankle_ft/wrench``,
and ``/joint_states`` LAST (it closes the tick's set; ``frame_id`` = the episode), and
``/diagnostics`` at 1 Hz (wall) and on change.  Subscribes ``/joint_commands`` and
``/heeltoe_sim/push``; serves ``/heeltoe_sim/reset`` (std_srvs/Trigger: a fresh world at t = 0,
stand pose, a new episode; in lockstep with a controller answering, it waits for the controller
from its first tick).  The decisions live in ROS-free cores, run by the stepping loop
(:class:`heeltoe_sim.sim_loop.SimLoop`): the lockstep protocol
(:mod:`heeltoe_msgs_py.lockstep`: wait for the tick's command, re-send the observation, step on
the held command after ``lockstep_timeout``) and which command steps a tick
(:mod:`heeltoe_sim.command_slot`), real-time pacing (:mod:`heeltoe_sim.pacer`), pushes
(:mod:`heeltoe_sim.push_schedule`), the controller's presence (:mod:`heeltoe_sim.controller_presence`),
the diagnostics (:mod:`heeltoe_sim.sim_diagnostics`) and the parameters
(:mod:`heeltoe_sim.sim_parameters`, :mod:`heeltoe_sim.realism_params`).  In lockstep the stream is
a pure function of the commands: two identical runs give bit-identical ``/joint_states``.  A
malformed or invalid command is refused and counted (``refused_commands``), never applied.

Threads: the stepping loop runs in its own thread and publishes the observation as CDR bytes
(:func:`heeltoe_msgs_py.sensor_wire.observation_payloads`); the commands arrive as bytes on a lean
loop of their own (:mod:`heeltoe_msgs_py.lean_loop`); the executor (main thread, spun by
:func:`heeltoe_msgs_py.base_node.run_node`) receives pushes and reset requests; all hand over
to the stepping loop under one condition variable.  The node is its own clock source, so it never
reads its ROS clock: pacing and timeouts use ``time.monotonic``.
"""

from __future__ import annotations

import threading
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

from heeltoe_model.robot import load_robot
from heeltoe_msgs_py import base_node as bn
from heeltoe_msgs_py import contract as c
from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py import sensor_wire as sw
from heeltoe_msgs_py.lean_loop import LeanLoop
from heeltoe_msgs_py.lockstep import parse_episode, stamp_ns
from heeltoe_msgs_py.types import JointCommand, MessageError, Observation
from heeltoe_sim import realism_params
from heeltoe_sim import sim_parameters as sp
from heeltoe_sim.backend import SimError
from heeltoe_sim.controller_presence import Note
from heeltoe_sim.push_schedule import frame_error
from heeltoe_sim.realism import RealismError
from heeltoe_sim.sim_loop import RESET_TIMEOUT, SimLoop, SimPorts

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
        bn.declare_specs(self, sp.parameter_specs())
        # sensor models, model mismatch, engine (their defaults depend on the robot: its friction)
        bn.declare_specs(self, realism_params.parameter_specs(load_robot(self.get_parameter("robot_config").value)))

    def _set_up(self) -> None:
        """The rest of the start-up: the robot, the world, topics, the stepping thread."""
        self._robot = load_robot(self.get_parameter("robot_config").value)
        try:
            realism = realism_params.read(self, self._robot)
        except RealismError as bad:
            raise SimError(str(bad)) from bad
        settings = sp.read(self)
        err = sp.check_settings(settings, self._robot)
        if err:
            raise SimError(err)

        pub = lambda typ, spec: self.create_publisher(typ, spec.name, bn.qos_profile(spec))  # noqa: E731
        # in publication order (conversions.observation_messages): /joint_states last
        self._pubs = (pub(Clock, c.TOPIC_CLOCK), pub(Odometry, c.TOPIC_ODOM), pub(Imu, c.TOPIC_IMU),
                      pub(WrenchStamped, c.TOPIC_L_ANKLE_FT), pub(WrenchStamped, c.TOPIC_R_ANKLE_FT),
                      pub(JointState, c.TOPIC_JOINT_STATES))
        pub_js = self._pubs[-1]
        # the contract gives both F/T topics a frame_id (TopicSpec.frame_id is optional in general)
        self._ft_frames = (cast(str, c.TOPIC_L_ANKLE_FT.frame_id), cast(str, c.TOPIC_R_ANKLE_FT.frame_id))
        self._pub_diag = pub(DiagnosticArray, c.TOPIC_DIAGNOSTICS)
        self._tick_msgs: list[tuple[object, object]] = []  # (publisher, message) of the current tick
        ports = SimPorts(self._publish, self._republish, lambda: self.count_publishers(c.TOPIC_JOINT_COMMANDS.name),
                         pub_js.get_subscription_count, self._say, self.get_logger().warning, self._diagnostics,
                         lambda: realism_params.read(self, self._robot))
        prio = int(self.get_parameter("thread_priority").value)
        self._loop = SimLoop(self._robot, settings, realism, bool(self.get_parameter("gui").value), ports, prio)

        sub = lambda typ, spec, cb: self.create_subscription(typ, spec.name, cb, bn.qos_profile(spec))  # noqa: E731
        # the lockstep's hot path: the commands as CDR bytes on a lean loop (heeltoe_msgs_py.lean_loop)
        self._lane = LeanLoop(self, "heeltoe-sim-commands", self.get_logger().warning, priority=prio)
        spec = c.TOPIC_JOINT_COMMANDS
        self._lane.subscribe(spec.name, JointState, bn.qos_profile(spec), self._on_command, raw=True)
        sub(WrenchStamped, c.TOPIC_PUSH, self._on_push)
        self.create_service(Trigger, c.SERVICE_RESET, self._on_reset)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        bn.enforce_parameter_types(self)

        self._thread = threading.Thread(target=self._run, name="heeltoe-sim-loop", daemon=True)
        self._thread.start()
        s = settings
        self.get_logger().info(
            f"sim ready: {s.physics_rate_hz:g} Hz physics, {s.control_rate_hz:g} Hz ticks, "
            f"{'lockstep' if s.lockstep else f'real time x{s.real_time_factor:g}'}, robot {self._robot.source}"
        )

    # ---- parameters ---------------------------------------------------------------------------
    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Ranges, the integer rate ratio and the stand height's reach, on the candidate set."""
        reason = sp.refusal(self._loop.settings, [(p.name, p.value) for p in params], self._robot)
        reason = reason or realism_params.check(self, self._robot, params)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def _apply_parameters(self, params: list[Parameter]) -> None:
        if self._loop.apply_settings(sp.read(self)):
            self.get_logger().info("physics/control rate or stand height changed: applied at the next reset")
        if any(p.name in realism_params.NAMES for p in params):
            self.get_logger().info("engine, sensor or model-mismatch parameters changed: applied at the next reset")

    # ---- executor-thread callbacks -------------------------------------------------------------
    def _on_command(self, data: bytes, _info: object) -> None:
        """A ``/joint_commands`` message as CDR bytes (the command loop's thread)."""
        try:
            sample, (sec, nanosec), frame = sw.joint_state_from(data, c.JOINT_NAMES)
            vel = sample.velocity if sample.velocity is not None else np.zeros(len(c.JOINT_NAMES))
            cmd = self._loop.backend.validate_command(JointCommand(sample.position, vel))
        except (MessageError, SimError) as err:
            self._loop.refuse_command(str(err))
            self.get_logger().warning(f"refused /joint_commands: {err}", throttle_duration_sec=1.0)
            return
        self._loop.offer_command(sec * 1_000_000_000 + nanosec, parse_episode(frame), cmd)

    def _on_push(self, msg: WrenchStamped) -> None:
        try:
            w = cv.wrench_to_arrays(msg)
            why = frame_error(msg.header.frame_id)
            if why:
                raise MessageError(why)
        except MessageError as err:
            self._loop.refuse_push()
            self.get_logger().warning(f"refused /heeltoe_sim/push: {err}")
            return
        warning = self._loop.add_push(stamp_ns(msg.header.stamp), w.force, msg.header.frame_id)
        if warning:
            self.get_logger().warning(warning)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        ok = self._loop.reset()
        loop = self._loop
        response.success = bool(ok)
        response.message = (loop.presence.reset_message(loop.settings.lockstep, loop.controller_reachable) if ok
                            else f"reset did not complete within {RESET_TIMEOUT:g} s")
        return response

    # ---- the stepping thread -------------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._loop.stop.is_set():
                self._loop.tick_once()
        except Exception as err:  # noqa: BLE001 - a dying context during shutdown lands here too
            if not self._loop.stop.is_set() and self.context.ok():
                import traceback

                traceback.print_exc()
                self.get_logger().error(f"stepping loop stopped: {err!r}")
                try:
                    arr = bn.make_diagnostics(self, bn.DIAG_ERROR, f"stepping loop stopped: {err!r}",
                                              {"ticks": self._loop.ticks})
                    self._pub_diag.publish(arr)
                except Exception:  # noqa: BLE001
                    pass

    def _say(self, note: Note | None) -> None:
        if note is not None:
            level, text, throttle = note
            log = getattr(self.get_logger(), level)
            log(text) if throttle is None else log(text, throttle_duration_sec=throttle)

    # ---- publishing ---------------------------------------------------------------------------
    def _publish(self, obs: Observation, episode: str) -> None:
        stamp = cv.sec_to_stamp(obs.t)
        payloads = sw.observation_payloads(obs, stamp.sec, stamp.nanosec, episode, self._ft_frames)
        self._tick_msgs = list(zip(self._pubs, payloads, strict=True))
        self._republish()

    def _republish(self) -> None:
        """The current tick's observation (again, bit-identical: the lockstep re-send)."""
        for pub, msg in self._tick_msgs:
            pub.publish(msg)  # type: ignore[attr-defined]

    def _diagnostics(self, level: str, message: str, values: dict[str, object], t: float) -> None:
        arr = bn.make_diagnostics(self, DIAG_LEVELS[level], message, values)
        arr.header.stamp = cv.sec_to_stamp(t)
        self._pub_diag.publish(arr)

    # ---- life cycle -----------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the command loop, the stepping thread and the physics (called by ``run_node`` on shutdown)."""
        self._lane.close()
        self._loop.close(self._thread)


_ENTRY = bn.NodeEntry(SimNode)
parameter_names = _ENTRY.parameter_names  # every parameter name of the node (walk.py checks overrides against them)
parameter_defaults = _ENTRY.parameter_defaults  # each declared parameter's default (the README's table)
main = _ENTRY.main  # the console script

if __name__ == "__main__":
    main()
