"""ROS 2 node ``heeltoe_controller``: the thin adapter around :class:`PreviewController`.

Subscribes ``/joint_states``, ``/l_ankle_ft/wrench``, ``/r_ankle_ft/wrench``, ``/imu/data``,
``/heeltoe_sim/odom`` (state QoS) and the plan: ``/heeltoe_planner/joint_trajectory``,
``/heeltoe_planner/zmp_reference``, ``/heeltoe_planner/com_reference`` (latched).  Publishes
``/joint_commands`` (12 names, positions + velocities, ``header.stamp`` = the stamp of the
observation it answers, copied bit for bit, ``frame_id`` its episode tag),
``/heeltoe_controller/zmp_measured`` (only while defined), ``/heeltoe_controller/zmp_reference``
(PointStamped, odom), ``/heeltoe_controller/odom`` (the trunk estimate),
``/heeltoe_controller/step_request`` (:mod:`heeltoe_controller.step_request`) and
``/diagnostics`` (1 Hz on the wall clock, so that it keeps coming while sim time stalls, and on
every state change; values: :mod:`heeltoe_controller.node_diagnostics`).  Serves
``/heeltoe_controller/start`` (std_srvs/Trigger, :mod:`heeltoe_controller.start_gate`).

The decisions live in ROS-free cores that :class:`heeltoe_controller.node_session.NodeSession`
runs; this node only converts messages, publishes and owns the timers: the observation sets by
stamp, episodes (a sim reset: back to IDLE), lockstep re-sends and tick timing
(:mod:`heeltoe_controller.stamp_sets`, :mod:`heeltoe_msgs_py.lockstep`); freshness (data older
than ``sensor_timeout`` -> FAULT, the held command republished; :mod:`heeltoe_controller.observation_intake`);
plans, plan updates and gains prepared on a worker thread (:mod:`heeltoe_controller.plan_intake`,
:mod:`heeltoe_controller.plan_switch`, :mod:`heeltoe_controller.splice`); parameters, validated
on-set without side effects (:mod:`heeltoe_controller.node_parameters`).  Threads: the five sensor
topics arrive as CDR bytes on a lean loop of their own (:mod:`heeltoe_msgs_py.lean_loop`, decoded
by :mod:`heeltoe_controller.sensor_decode`), which also computes the tick a completed set asks
for; the timer (rate_hz, node clock, ``use_sim_time`` true by default), plans, the service and
parameters run on the executor thread; one lock around every callback.  Malformed messages
(:class:`heeltoe_msgs_py.types.MessageError`) are dropped, counted.
"""

from __future__ import annotations

import functools
import threading
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from heeltoe_controller import node_parameters as params
from heeltoe_controller.controller_config import ControllerConfig, ControllerConfigError
from heeltoe_controller.estimator import quat_from_rotation
from heeltoe_controller.node_session import NodeSession, Tick
from heeltoe_controller.plan_intake import PlanReaders
from heeltoe_controller.sensor_decode import decode_sensor
from heeltoe_controller.stamp_sets import Admit, Next
from heeltoe_controller.step_request import request_message
from heeltoe_model.robot import load_robot
from heeltoe_msgs_py import base_node as bn
from heeltoe_msgs_py import contract as c
from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py import plan_messages as pm
from heeltoe_msgs_py import sensor_wire as sw
from heeltoe_msgs_py.lean_loop import LeanLoop
from heeltoe_msgs_py.lockstep import Stamp
from heeltoe_msgs_py.types import JointCommand, MessageError

SENSOR_TOPICS = (c.TOPIC_JOINT_STATES, c.TOPIC_L_ANKLE_FT, c.TOPIC_R_ANKLE_FT, c.TOPIC_IMU, c.TOPIC_ODOM)
PLAN_TOPICS = (c.TOPIC_PLAN_JOINT_TRAJECTORY, c.TOPIC_PLAN_ZMP, c.TOPIC_PLAN_COM)
DIAG_LEVELS = {"ok": bn.DIAG_OK, "warn": bn.DIAG_WARN, "error": bn.DIAG_ERROR}
SENSOR_NAMES = tuple(t.name for t in SENSOR_TOPICS)
PLAN_NAMES = tuple(t.name for t in PLAN_TOPICS)


class ControllerNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__(c.NODE_CONTROLLER)
        overrides = getattr(self, "_parameter_overrides", {})
        if "use_sim_time" not in overrides:  # contract: sim time unless told otherwise
            self.set_parameters([Parameter("use_sim_time", value=True)])
        self._declare_parameters()
        bn.check_parameter_overrides(self)  # an undeclared name: the node exits 2 before it computes gains
        self._set_up()

    def _declare_parameters(self) -> None:
        """Declare every controller parameter (also run by :func:`parameter_names`, on a recorder)."""
        bn.declare_specs(self, params.parameter_specs())

    def _set_up(self) -> None:
        """The rest of the start-up: the config, the core controller, topics, timers."""
        try:
            config = params.config_from(self._get, {})
        except ControllerConfigError as err:
            raise SystemExit(f"invalid controller parameters: {err}") from err
        robot = load_robot(str(self._get("robot_config")) or None)
        self.s = NodeSession(robot, config, self._get, SENSOR_NAMES, PLAN_NAMES, self.get_logger(),
                             PlanReaders(pm.joint_trajectory_to_arrays, pm.path_to_arrays))
        pub = lambda typ, spec: self.create_publisher(typ, spec.name, bn.qos_profile(spec))  # noqa: E731
        self._pub_cmd, self._pub_zmp, self._pub_est, self._pub_ref, self._pub_diag, self._pub_step = (
            pub(JointState, c.TOPIC_JOINT_COMMANDS), pub(PointStamped, c.TOPIC_ZMP_MEASURED),
            pub(Odometry, c.TOPIC_CONTROLLER_ODOM), pub(PointStamped, c.TOPIC_ZMP_REFERENCE),
            pub(DiagnosticArray, c.TOPIC_DIAGNOSTICS), pub(PointStamped, c.TOPIC_STEP_REQUEST))
        sub = lambda typ, spec, cb: self.create_subscription(typ, spec.name, cb, bn.qos_profile(spec))  # noqa: E731
        # the lockstep's hot path: the five sensor topics as CDR bytes on a lean loop of their own
        # (heeltoe_msgs_py.lean_loop), not on the executor; every callback holds the loop's lock
        self._lane = LeanLoop(self, "heeltoe-controller-sensors", self.get_logger().warning, threading.RLock(),
                              int(self._get("thread_priority")))
        self._locked = self._lane.locked
        for spec, typ in zip(SENSOR_TOPICS, (JointState, WrenchStamped, WrenchStamped, Imu, Odometry), strict=True):
            self._lane.subscribe(spec.name, typ, bn.qos_profile(spec), functools.partial(self._on_raw, spec.name), raw=True)
        for typ, spec in zip((JointTrajectory, Path, Path), PLAN_TOPICS, strict=True):
            sub(typ, spec, self._locked(functools.partial(self.s.offer_plan, spec.name)))  # built on the worker
        self.create_service(Trigger, c.SERVICE_START, self._locked(self._on_start))
        self.add_on_set_parameters_callback(self._locked(self._validate_parameters))
        self.add_post_set_parameters_callback(self._locked(self._parameters_set))
        bn.enforce_parameter_types(self)
        self._timer = self.create_timer(config.dt, self._locked(self._on_timer))
        self._diag_timer = self.create_timer(1.0, self._locked(self._publish_diagnostics),
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        cfg, ms = config, self.s.ctrl.prepared.synthesis_ms  # ms: the gains' synthesis time
        self.get_logger().info(f"controller ready: {cfg.rate_hz:g} Hz, preview {cfg.preview_time:g} s ({cfg.preview_steps} "
                               f"steps), gains in {ms:.2f} ms, use_sim_time={self._get('use_sim_time')}")

    def close(self) -> None:
        self._lane.close()  # the sensor loop's thread and subscriptions
        self.s.close()  # the preparation worker

    # ---- parameters ------------------------------------------------------------------------------
    def _get(self, name: str) -> Any:  # a parameter's current value
        return self.get_parameter(name).value

    def _validate_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        """On-set: build the would-be config; refuse with the reason (no side effects)."""
        why = self.s.refusal([(p.name, p.value) for p in changes], self._get)
        return SetParametersResult(successful=why is None, reason=why or "")

    def _parameters_set(self, changed: list[Parameter]) -> None:
        """Post-set: remember the new config; gains are prepared on the worker (see _sync)."""
        tuned = self.s.parameters_changed({p.name for p in changed}, self._get)
        if tuned:
            self.get_logger().info(f"parameters changed ({', '.join(tuned)}): new gains on the worker")
            self._sync()

    # ---- worker synchronisation and plans ----------------------------------------------------------
    def _sync(self) -> None:
        """Bring the controller to (target config, target plan) -- computed off the tick."""
        offered, config = self.s.sync()
        if offered:  # a plan update spliced in or refused
            self._publish_diagnostics()  # the planner follows which plan runs (plan_seq, walk_start_s)
        if config is not None:
            self._apply_rate(config)

    def _apply_rate(self, config: ControllerConfig) -> None:
        if abs(config.dt - self.s.period) > 1e-12:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(config.dt, self._locked(self._on_timer))
            self.s.period = config.dt

    # ---- sensors -------------------------------------------------------------------------------------
    def _store(self, topic: str, stamp: Stamp, sample: Any, tag: str | None = None) -> None:
        ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        adm = self.s.admit(topic, ns, tag)
        if adm.kind is Admit.RESEND:  # a re-send of the tick answered last: the same answer again
            bn.publish(self, self._pub_cmd, adm.cached)
            return
        if adm.kind is Admit.DROP:
            return
        if adm.kind is Admit.NEW_EPISODE:  # a sim reset: the session reset the controller to IDLE
            self._check_state_change()
        nxt = self.s.keep(topic, ns, stamp, sample, adm)
        if nxt is Next.TICK:
            self._tick(ns)
        elif nxt is Next.HOLD:
            self._answer_held(ns)  # FAULT: hold, but answer the tick so a lockstep sim steps on

    def _on_raw(self, topic: str, data: bytes, _info: Any) -> None:
        """A sensor message as CDR bytes (the sensor loop's thread, under its lock): decoded, stored."""
        try:
            sample, stamp, tag = decode_sensor(topic, data)
        except MessageError as err:
            self.s.counters.dropped[topic] += 1
            self.get_logger().warning(f"dropped a {topic} message: {err}", throttle_duration_sec=1.0)
            return
        self._store(topic, stamp, sample, tag)

    # ---- ticks ---------------------------------------------------------------------------------------
    def _on_timer(self) -> None:
        """Tick due: answer the newest complete new set, else defer; check freshness."""
        now = self.get_clock().now().nanoseconds * 1e-9
        self._sync()
        freshness = self.s.check_freshness(now)
        if freshness:  # FAULT set or cleared
            self._check_state_change()
        if freshness == "stale":
            return
        ns = self.s.due()
        if ns is not None:  # else the tick is answered when its set completes (_store)
            self._tick(ns)

    def _tick(self, ns: int) -> None:
        if not self.context.ok():
            return
        self._sync()
        tick = self.s.tick(ns)
        out, t = tick.out, tick.t
        self._publish_command(ns, tick.stamp, out.command)
        if out.zmp_measured is not None:
            bn.publish(self, self._pub_zmp, sw.point_stamped_payload(t, (out.zmp_measured[0], out.zmp_measured[1], 0.0)))
        bn.publish(self, self._pub_ref, sw.point_stamped_payload(t, (out.zmp_reference[0], out.zmp_reference[1], 0.0)))
        self._publish_estimate(tick)
        req = self.s.step_request(tick)  # after the command is out
        if req is not None:
            d = req.displacement
            bn.publish(self, self._pub_step, cv.point_stamped(t, (float(d[0]), float(d[1]), 0.0)))
            self.get_logger().warning(request_message(req))
        self._check_state_change()

    def _publish_estimate(self, tick: Tick) -> None:
        """The trunk state estimator's pose (and finite-difference twist) as ``/heeltoe_controller/odom``."""
        est = self.s.ctrl.estimator
        if est is None or est.R is None:
            return
        self.s.counters.est_us.append(est.last_us)
        bn.publish(self, self._pub_est, sw.odometry_payload(tick.t, est.p, quat_from_rotation(est.R), est.v, est.w))

    def _publish_command(self, ns: int, stamp: Stamp, cmd: JointCommand) -> None:
        # stamped as the observation it answers, frame_id the episode answered
        data = sw.joint_command_payload(stamp.sec, stamp.nanosec, self.s.gate.episode, cmd.position, cmd.velocity)
        self.s.gate.answered(ns, data)  # cached for re-sends
        bn.publish(self, self._pub_cmd, data)

    def _answer_held(self, ns: int) -> None:
        """Answer the observation stamped ``ns`` with the held command (FAULT)."""
        stamp = self.s.gate.hold(ns)
        if stamp is not None:
            self._publish_command(ns, stamp, self.s.ctrl.held_command())

    # ---- service and diagnostics ------------------------------------------------------------------------
    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._sync()
        response.success, response.message = self.s.start_request(self.get_clock().now().nanoseconds * 1e-9)
        return response  # a success is taken by the next tick: plan time 0 = its stamp

    def _check_state_change(self) -> None:
        change = self.s.state_changed()
        if change is not None:
            self.get_logger().info(f"state {change[0]} -> {change[1]}")
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        self._sync()
        level, msg, values = self.s.diagnostics()
        values["sensor_thread"] = self._lane.policy  # its scheduling: 'fifo N' or 'normal'
        bn.publish(self, self._pub_diag, bn.make_diagnostics(self, DIAG_LEVELS[level], msg, values))


_ENTRY = bn.NodeEntry(ControllerNode, unbuffered=True)
parameter_names = _ENTRY.parameter_names  # every parameter name of the node (walk.py checks overrides against them)
parameter_defaults = _ENTRY.parameter_defaults  # each declared parameter's default (the README's table)
main = _ENTRY.main  # the console script

if __name__ == "__main__":
    main()
