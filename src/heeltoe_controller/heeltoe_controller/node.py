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

The decisions live in ROS-free cores, this node only wires them: the observation sets by stamp,
episodes (a sim reset: the controller back to IDLE), the lockstep re-sends and the tick timing
(:mod:`heeltoe_controller.stamp_sets`, :mod:`heeltoe_msgs_py.lockstep`); freshness (sensor data
older than ``sensor_timeout`` -> FAULT, the held command republished;
:mod:`heeltoe_controller.observation_intake`); plans, plan updates and the preparation of gains
and grids on a worker thread (:mod:`heeltoe_controller.plan_intake`,
:mod:`heeltoe_controller.plan_switch`, :mod:`heeltoe_controller.splice`); parameters, validated in
the on-set callback without side effects (:mod:`heeltoe_controller.node_parameters`).  The timer
(rate_hz, node clock, ``use_sim_time`` true by default) and the callbacks run on the executor
thread.  Malformed messages (:class:`heeltoe_msgs_py.conversions.MessageError`) are dropped, counted.
"""

from __future__ import annotations

import functools
import os
import time
from concurrent.futures import ThreadPoolExecutor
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
from heeltoe_controller.controller import ControllerConfig, ControllerConfigError, PreviewController
from heeltoe_controller.estimator import quat_from_rotation
from heeltoe_controller.node_diagnostics import NodeCounters, diagnostic_level, diagnostic_values
from heeltoe_controller.observation_intake import check_freshness, observation_from, stale_topics, stamp_ns
from heeltoe_controller.plan_intake import PlanIntake
from heeltoe_controller.plan_switch import PlanSwitch
from heeltoe_controller.stamp_sets import Admit, Next, ObservationGate
from heeltoe_controller.start_gate import StartGate
from heeltoe_controller.step_adjust import StepMonitor
from heeltoe_controller.step_request import StepWatch, request_message
from heeltoe_msgs_py import base_node as bn
from heeltoe_msgs_py import contract as c
from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py.lockstep import parse_episode
from heeltoe_msgs_py.parameter_names import declared_defaults, declared_names
from heeltoe_msgs_py.robot import load_robot
from heeltoe_msgs_py.types import JointCommand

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
        for p in params.parameter_specs():
            if p.kind == "float":
                desc = bn.float_descriptor(p.description, p.lo, p.hi, read_only=p.read_only)
            elif p.kind == "int":
                desc = bn.int_descriptor(p.description, int(p.lo), int(p.hi), read_only=p.read_only)
            elif p.kind == "bool":
                desc = bn.bool_descriptor(p.description, read_only=p.read_only)
            else:
                desc = bn.string_descriptor(p.description, read_only=p.read_only, choices=p.choices)
            self.declare_parameter(p.name, p.default, desc)

    def _set_up(self) -> None:
        """The rest of the start-up: the config, the core controller, topics, timers."""
        try:
            self._config = params.config_from(self._get, {})
        except ControllerConfigError as err:
            raise SystemExit(f"invalid controller parameters: {err}") from err
        self._robot = load_robot(str(self._get("robot_config")) or None)
        self.ctrl = PreviewController(self._robot, None, self._config)
        self._start = StartGate(bool(self._get("autostart")), float(self._get("start_delay")))
        # ---- state shared with callbacks (the ROS-free cores) ------------------------------------
        self._gate = ObservationGate(len(SENSOR_TOPICS), c.TOPIC_JOINT_STATES.name, self._config.dt)
        self._n = NodeCounters(topics=SENSOR_NAMES + PLAN_NAMES)  # for /diagnostics
        self._plans = PlanIntake(PLAN_NAMES, c.TOPIC_PLAN_JOINT_TRAJECTORY.name)
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="controller-prepare")
        self._switch = PlanSwitch(self._worker.submit, self._n, self.get_logger())
        self._last_state = self.ctrl.state
        self._step_watch = StepWatch(StepMonitor(self._robot, params.step_config(self._get, {})))
        self._step_monitor = self._step_watch.monitor
        # ---- graph ---------------------------------------------------------------------------------
        pub = lambda typ, spec: self.create_publisher(typ, spec.name, bn.qos_profile(spec))  # noqa: E731
        self._pub_cmd = pub(JointState, c.TOPIC_JOINT_COMMANDS)
        self._pub_zmp = pub(PointStamped, c.TOPIC_ZMP_MEASURED)
        self._pub_est = pub(Odometry, c.TOPIC_CONTROLLER_ODOM)
        self._pub_ref = pub(PointStamped, c.TOPIC_ZMP_REFERENCE)
        self._pub_diag = pub(DiagnosticArray, c.TOPIC_DIAGNOSTICS)
        self._pub_step = pub(PointStamped, c.TOPIC_STEP_REQUEST)
        sub = lambda typ, spec, cb: self.create_subscription(typ, spec.name, cb, bn.qos_profile(spec))  # noqa: E731
        sub(JointState, c.TOPIC_JOINT_STATES, self._on_joint_states)
        sub(WrenchStamped, c.TOPIC_L_ANKLE_FT, lambda m: self._on_wrench(c.TOPIC_L_ANKLE_FT, m))
        sub(WrenchStamped, c.TOPIC_R_ANKLE_FT, lambda m: self._on_wrench(c.TOPIC_R_ANKLE_FT, m))
        sub(Imu, c.TOPIC_IMU, lambda m: self._on_sensor(c.TOPIC_IMU.name, m, cv.imu_to_arrays))
        sub(Odometry, c.TOPIC_ODOM, lambda m: self._on_sensor(c.TOPIC_ODOM.name, m, cv.odometry_to_arrays))
        for typ, spec in zip((JointTrajectory, Path, Path), PLAN_TOPICS, strict=True):
            sub(typ, spec, functools.partial(self._on_plan, spec.name))
        self.create_service(Trigger, c.SERVICE_START, self._on_start)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._parameters_set)
        bn.enforce_parameter_types(self)
        self._timer = self.create_timer(self._config.dt, self._on_timer)
        self._timer_period = self._config.dt
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        cfg, ms = self._config, self.ctrl.prepared.synthesis_ms
        self.get_logger().info(f"controller ready: {cfg.rate_hz:g} Hz, preview {cfg.preview_time:g} s ({cfg.preview_steps} "
                               f"steps), gains in {ms:.2f} ms, use_sim_time={self._get('use_sim_time')}")

    def close(self) -> None:
        self._worker.shutdown(wait=False, cancel_futures=True)

    # ---- parameters ------------------------------------------------------------------------------
    def _get(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _validate_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        """On-set: build the would-be config; refuse with the reason (no side effects)."""
        why = params.refusal([(p.name, p.value) for p in changes], self._get, self._config,
                             self._plans.latest_trunk_model)
        return SetParametersResult(successful=True) if why is None else SetParametersResult(successful=False, reason=why)

    def _parameters_set(self, changed: list[Parameter]) -> None:
        """Post-set: remember the new config; gains are prepared on the worker (see _sync)."""
        names = {p.name for p in changed}
        if "autostart" in names:
            self._start.autostart = bool(self._get("autostart"))
        if "start_delay" in names:
            self._start.start_delay = float(self._get("start_delay"))
        if names & set(params.STEP_PARAMETERS):
            self._step_monitor.config = params.step_config(self._get, {})
        tuned = names & (set(params.TUNABLE) | set(params.CONFIG_STEP_PARAMETERS))
        if tuned:
            self._config = params.config_from(self._get, {})
            self._switch.config_changed(self._config)
            self.get_logger().info(f"parameters changed ({', '.join(sorted(tuned))}): new gains on the worker")
            self._sync()

    # ---- worker synchronisation and plans ----------------------------------------------------------
    def _sync(self) -> None:
        """Bring the controller to (target config, target plan) -- computed off the tick."""
        if self._switch.offer_pending(self.ctrl):  # a plan update spliced in or refused
            self._publish_diagnostics()  # the planner follows which plan runs (plan_seq, walk_start_s)
        config = self._switch.bring(self.ctrl, self._config)
        if config is not None:
            self._apply_rate(config)

    def _apply_rate(self, config: ControllerConfig) -> None:
        if abs(config.dt - self._timer_period) > 1e-12:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(config.dt, self._on_timer)
            self._timer_period = config.dt

    def _on_plan(self, topic: str, msg: Any) -> None:
        msgs = self._plans.offer(topic, msg)
        if msgs is not None:  # built on the worker; the done callback runs there too (or here, if done)
            fut = self._worker.submit(self._switch.build, self._robot, self.ctrl, lambda: self._config, msgs, PLAN_NAMES)
            fut.add_done_callback(lambda f: self._switch.built(f, self.ctrl))

    # ---- sensors -------------------------------------------------------------------------------------
    def _store(self, topic: str, stamp: Any, sample: Any, tag: str | None = None) -> None:
        ns = stamp_ns(stamp)
        adm = self._gate.admit(topic, ns, tag, self._timer_period)
        if adm.kind is Admit.RESEND:  # a re-send of the tick answered last: the same answer again
            self._publish(self._pub_cmd, adm.cached)
            return
        if adm.kind is Admit.DROP:
            return
        if adm.kind is Admit.NEW_EPISODE:
            self._time_reset(ns, adm.last_answered_ns)
        nxt = self._gate.keep(topic, ns, stamp, sample, adm.fresh, self._timer_period, self.ctrl.state == "FAULT")
        if nxt is Next.TICK:
            self._tick(ns)
        elif nxt is Next.HOLD:
            self._answer_held(ns)  # FAULT: hold, but answer the tick so a lockstep sim steps on

    def _time_reset(self, ns: int, last_answered_ns: int | None) -> None:
        """Stamps went back (a sim reset): a new episode -- forget the old stamps, back to IDLE."""
        self._n.time_resets += 1
        self.get_logger().warning(
            f"observation time went back to {ns * 1e-9:.3f} s (last answered "
            f"{(last_answered_ns or 0) * 1e-9:.3f} s): new episode, controller reset to IDLE"
        )
        self._gate.new_episode(ns)
        self._start.new_episode(ns * 1e-9)
        self.ctrl.reset()
        self._step_monitor.reset()
        self._check_state_change()

    def _on_sensor(self, topic: str, msg: Any, convert: Any, *args: Any, tag: str | None = None) -> None:
        try:
            sample = convert(msg, *args)
        except cv.MessageError as err:
            self._n.dropped[topic] += 1
            self.get_logger().warning(f"dropped a {topic} message: {err}", throttle_duration_sec=1.0)
            return
        self._store(topic, msg.header.stamp, sample, tag)

    def _on_joint_states(self, msg: JointState) -> None:
        self._on_sensor(c.TOPIC_JOINT_STATES.name, msg, cv.joint_state_to_arrays, c.JOINT_NAMES,
                        tag=parse_episode(msg.header.frame_id))

    def _on_wrench(self, spec: Any, msg: WrenchStamped) -> None:
        self._on_sensor(spec.name, msg, cv.wrench_to_arrays, spec.frame_id)

    # ---- ticks ---------------------------------------------------------------------------------------
    def _on_timer(self) -> None:
        """Tick due: answer the newest complete new set, else defer; check freshness."""
        now = self.get_clock().now().nanoseconds * 1e-9
        self._sync()
        freshness = check_freshness(self.ctrl, self._n, self._stale_topics(now), self._config.sensor_timeout, now)
        if freshness:  # FAULT set or cleared
            self._check_state_change()
        if freshness == "stale":
            return
        ns = self._gate.due(self._timer_period)
        if ns is not None:  # else the tick is answered when its set completes (_store)
            self._tick(ns)

    def _stale_topics(self, now: float) -> list[tuple[str, float]]:
        return stale_topics(self._gate.sets.last_stamp, SENSOR_NAMES, now, self._config.sensor_timeout)

    def _tick(self, ns: int) -> None:
        if not self.context.ok():
            return
        self._sync()
        entry, stamp, missed = self._gate.take(ns, self._timer_period)
        t = ns * 1e-9
        self._n.missed += missed
        check_freshness(self.ctrl, self._n, [], self._config.sensor_timeout, t)  # a complete set ends a FAULT
        started = self._start.at_tick(t, self.ctrl, self._switch.target, self._step_monitor)
        if started is not None:
            (self.get_logger().info if started[0] else self.get_logger().warning)(started[1])
        obs = observation_from(entry, t, *SENSOR_NAMES)
        tic = time.perf_counter()
        out = self.ctrl.update(obs, t)
        self._n.tick_us.append((time.perf_counter() - tic) * 1e6)
        self._n.ticks += 1
        self._publish_command(ns, stamp, out.command)
        if out.zmp_measured is not None:
            self._publish(self._pub_zmp, cv.point_stamped(t, (out.zmp_measured[0], out.zmp_measured[1], 0.0)))
        self._publish(self._pub_ref, cv.point_stamped(t, (out.zmp_reference[0], out.zmp_reference[1], 0.0)))
        self._publish_estimate(t)
        self._n.last_error = out.zmp_error
        req = self._step_watch.update(self.ctrl, obs.base_linear_velocity, out, t)  # after the command is out
        if req is not None:
            self._publish(self._pub_step, cv.point_stamped(t, (float(req.displacement[0]), float(req.displacement[1]), 0.0)))
            self.get_logger().warning(request_message(req))
        self._check_state_change()

    def _publish_estimate(self, t: float) -> None:
        """The trunk state estimator's pose (and finite-difference twist) as ``/heeltoe_controller/odom``."""
        est = self.ctrl.estimator
        if est is None or est.R is None:
            return
        self._n.est_us.append(est.last_us)
        self._publish(self._pub_est, cv.arrays_to_odometry(t, est.p, quat_from_rotation(est.R), est.v, est.w))

    def _publish(self, pub: Any, msg: Any) -> None:
        """Publish unless the process is shutting down (SIGINT races the executor)."""
        try:
            pub.publish(msg)
        except Exception as err:  # noqa: BLE001 - only tolerated once the context is gone
            # CI (stop 23): "publisher's context is invalid" while context.ok() still said True
            # (the signal handler was shutting the context down at that moment)
            if self.context.ok() and "context is invalid" not in str(err):
                raise

    def _publish_command(self, ns: int, stamp: Any, cmd: JointCommand) -> None:
        msg = JointState()
        msg.header.stamp = stamp
        msg.header.frame_id = self._gate.episode  # the episode of the observation answered
        self._gate.answered(ns, msg)
        msg.name = list(c.JOINT_NAMES)
        msg.position = cmd.position.tolist()
        msg.velocity = cmd.velocity.tolist()
        self._publish(self._pub_cmd, msg)

    def _answer_held(self, ns: int) -> None:
        """Answer the observation stamped ``ns`` with the held command (FAULT)."""
        stamp = self._gate.hold(ns)
        if stamp is not None:
            self._publish_command(ns, stamp, self.ctrl.held_command())

    # ---- service and diagnostics ------------------------------------------------------------------------
    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._sync()
        now = self.get_clock().now().nanoseconds * 1e-9
        fresh = bool(self._gate.sets.last_stamp) and not self._stale_topics(now)
        response.success, response.message = self._start.request(
            self.ctrl.reference is not None, fresh, self._n.fault_reason, self.ctrl.state, now)
        return response  # a success is taken by the next tick: plan time 0 = its stamp

    def _check_state_change(self) -> None:
        if self.ctrl.state != self._last_state:
            self.get_logger().info(f"state {self._last_state} -> {self.ctrl.state}")
            self._last_state = self.ctrl.state
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        self._sync()
        sw = self._switch
        values = diagnostic_values(self.ctrl, self._n, sw.splice, self._step_monitor, self._gate.lockstep, sw.target)
        level, msg = diagnostic_level(values, bool(self._gate.sets.last_stamp), self.ctrl.reference is not None)
        self._publish(self._pub_diag, bn.make_diagnostics(self, DIAG_LEVELS[level], msg, values))


def parameter_names() -> tuple[str, ...]:
    """Every parameter name the controller node has (its declarations, rclpy's and heeltoe's)."""
    return declared_names(ControllerNode._declare_parameters)


def parameter_defaults() -> dict[str, Any]:
    """Each parameter the controller node declares, with its declared default (the README's table lists them)."""
    return declared_defaults(ControllerNode._declare_parameters)


def main() -> None:
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    bn.main_wrapper(ControllerNode)


if __name__ == "__main__":
    main()
