"""ROS 2 node ``heeltoe_controller``: the thin adapter around :class:`PreviewController`.

Subscribes ``/joint_states``, ``/l_ankle_ft/wrench``, ``/r_ankle_ft/wrench``, ``/imu/data``,
``/heeltoe_sim/odom`` (state QoS) and the plan: ``/heeltoe_planner/joint_trajectory``,
``/heeltoe_planner/zmp_reference``, ``/heeltoe_planner/com_reference`` (latched).  Publishes
``/joint_commands`` (12 names, positions + velocities, ``header.stamp`` = the stamp of the
observation it answers, copied bit for bit), ``/heeltoe_controller/zmp_measured`` (only while
defined), ``/heeltoe_controller/zmp_reference`` (PointStamped, odom) and ``/diagnostics`` (1 Hz
on the wall clock, so that it keeps coming while sim time stalls, and on every state change).
Serves ``/heeltoe_controller/start`` (std_srvs/Trigger): with a plan, fresh sensors and the
state IDLE or DONE it succeeds and the walk starts at the next tick (plan time 0 = that tick's
stamp).  Observation stamps going back (a sim reset) start a new episode: the controller is
reset to IDLE.

Lockstep (:mod:`heeltoe_msgs_py.lockstep`): ``/joint_states`` carries the sim's episode tag in
``header.frame_id`` and every command copies the tag of the observation it answers.  A
``/joint_states`` of the tick answered last (a re-send of the sim, or a duplicate) is answered
again with the cached command, bit for bit, without computing the tick again
(``duplicate_observations``); an older one of the same episode is ignored
(``stale_observations``); a new tag is a new episode, like stamps going back.

Timing (the protocol agreed with the sim; the sets by stamp: :mod:`heeltoe_controller.stamp_sets`):
at tick t_k the sim publishes ``/clock = t_k`` and the five observation messages stamped t_k,
then (lockstep) waits for ``/joint_commands`` stamped t_k.  A tick is computed for the complete
set of a new stamp as soon as it is complete: when the timer (rate_hz, node clock,
``use_sim_time`` true by default) fires first, the tick is deferred until the last of the five
messages arrives (a timer offset from the sim's grid cannot stall lockstep).  The timer checks
freshness: sensor data older than ``sensor_timeout`` (node clock) -> FAULT (the last safe command
is held and republished, the reason named in diagnostics), recovery when fresh data returns.

Parameters (:mod:`heeltoe_controller.node_parameters`): declared with descriptor and range,
validated in the on-set callback (no side effects); accepted values are turned into gains on a
worker thread and swapped in atomically between ticks.  A new plan
(:mod:`heeltoe_controller.plan_intake`) is converted and prepared on the worker too; while
WALKING, FAULT or FALLEN it is refused (diagnostics and log say so; the old plan and the held
command stay; ``plan_status``, ``plans_refused``) and taken once the walk is done, resp. after
the reset that ends FALLEN; a plan *update* is spliced in while WALKING.  ``plan_seq`` names the
sequence number of the plan that runs.

Push recovery by stepping (issue #15, :mod:`heeltoe_controller.step_adjust`,
:mod:`heeltoe_controller.step_request`): with ``step_adjustment`` a capture point the plan can't
absorb publishes ``/heeltoe_controller/step_request`` (geometry_msgs/PointStamped, odom: move the
next free footstep by point.x, point.y; stamp = the tick's sim time); the tick's command is never
changed by it.  Malformed messages (NaN/inf, wrong names or lengths:
:class:`heeltoe_msgs_py.conversions.MessageError`) are dropped and counted per topic.  The
``/diagnostics`` values: :mod:`heeltoe_controller.node_diagnostics`.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import Future, ThreadPoolExecutor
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
from heeltoe_controller.controller import (
    ControllerConfig,
    ControllerConfigError,
    ControllerError,
    PreviewController,
    plan_model_conflict,
)
from heeltoe_controller.estimator import quat_from_rotation
from heeltoe_controller.node_diagnostics import NodeCounters, diagnostic_level, diagnostic_values
from heeltoe_controller.node_parameters import NODE_APPROACH_TIME  # noqa: F401 - re-exported (tools/closed_loop.py)
from heeltoe_controller.observation_intake import observation_from, stale_reason, stale_topics, stamp_ns
from heeltoe_controller.plan_intake import PlanIntake, reference_from_messages, refused_until, update_refusal
from heeltoe_controller.plan_switch import Preparation, wanted_reference
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_controller.splice import PlanUpdate, SpliceRefused, SpliceStats, offer, prepare_update
from heeltoe_controller.stamp_sets import StampSets
from heeltoe_controller.start_gate import autostart_now, start_answer, start_due
from heeltoe_controller.step_adjust import StepMonitor
from heeltoe_controller.step_request import StepWatch, request_message
from heeltoe_msgs_py.base_node import (
    DIAG_ERROR,
    DIAG_OK,
    DIAG_WARN,
    bool_descriptor,
    check_parameter_overrides,
    enforce_parameter_types,
    float_descriptor,
    int_descriptor,
    main_wrapper,
    make_diagnostics,
    qos_profile,
    string_descriptor,
)
from heeltoe_msgs_py.contract import (
    JOINT_NAMES,
    NODE_CONTROLLER,
    SERVICE_START,
    TOPIC_CONTROLLER_ODOM,
    TOPIC_DIAGNOSTICS,
    TOPIC_IMU,
    TOPIC_JOINT_COMMANDS,
    TOPIC_JOINT_STATES,
    TOPIC_L_ANKLE_FT,
    TOPIC_ODOM,
    TOPIC_PLAN_COM,
    TOPIC_PLAN_JOINT_TRAJECTORY,
    TOPIC_PLAN_ZMP,
    TOPIC_R_ANKLE_FT,
    TOPIC_STEP_REQUEST,
    TOPIC_ZMP_MEASURED,
    TOPIC_ZMP_REFERENCE,
)
from heeltoe_msgs_py.conversions import (
    MessageError,
    arrays_to_odometry,
    imu_to_arrays,
    joint_state_to_arrays,
    odometry_to_arrays,
    point_stamped,
    wrench_to_arrays,
)
from heeltoe_msgs_py.lockstep import ControllerLockstep, Verdict, parse_episode
from heeltoe_msgs_py.parameter_names import declared_names
from heeltoe_msgs_py.robot import load_robot
from heeltoe_msgs_py.types import JointCommand

SENSOR_TOPICS = (TOPIC_JOINT_STATES, TOPIC_L_ANKLE_FT, TOPIC_R_ANKLE_FT, TOPIC_IMU, TOPIC_ODOM)
PLAN_TOPICS = (TOPIC_PLAN_JOINT_TRAJECTORY, TOPIC_PLAN_ZMP, TOPIC_PLAN_COM)
DIAG_LEVELS = {"ok": DIAG_OK, "warn": DIAG_WARN, "error": DIAG_ERROR}
SENSOR_NAMES = tuple(t.name for t in SENSOR_TOPICS)


class ControllerNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__(NODE_CONTROLLER)
        overrides = getattr(self, "_parameter_overrides", {})
        if "use_sim_time" not in overrides:  # contract: sim time unless told otherwise
            self.set_parameters([Parameter("use_sim_time", value=True)])
        self._declare_parameters()
        check_parameter_overrides(self)  # an undeclared name: the node exits 2 before it computes gains
        self._set_up()

    def _declare_parameters(self) -> None:
        """Declare every controller parameter (also run by :func:`parameter_names`, on a recorder)."""
        for p in params.parameter_specs():
            if p.kind == "float":
                desc = float_descriptor(p.description, p.lo, p.hi, read_only=p.read_only)
            elif p.kind == "int":
                desc = int_descriptor(p.description, int(p.lo), int(p.hi), read_only=p.read_only)
            elif p.kind == "bool":
                desc = bool_descriptor(p.description, read_only=p.read_only)
            else:
                desc = string_descriptor(p.description, read_only=p.read_only, choices=p.choices)
            self.declare_parameter(p.name, p.default, desc)

    def _set_up(self) -> None:
        """The rest of the start-up: the config, the core controller, topics, timers."""
        try:
            self._config = params.config_from(self._get, {})
        except ControllerConfigError as err:
            raise SystemExit(f"invalid controller parameters: {err}") from err
        path = str(self.get_parameter("robot_config").value) or None
        self._robot = load_robot(path)
        self.ctrl = PreviewController(self._robot, None, self._config)
        self._autostart = bool(self.get_parameter("autostart").value)
        self._start_delay = float(self.get_parameter("start_delay").value)
        self._episode_t0: float | None = None  # stamp of this episode's first tick [s]

        # ---- state shared with callbacks ----------------------------------------------------
        self._sets = StampSets()  # the observation sets by stamp, freshness, episodes
        self._lockstep: ControllerLockstep[JointState] = ControllerLockstep(0.5 * self._config.dt * 1e9)
        self._pending_tick = False
        self._n = NodeCounters(topics=tuple(t.name for t in SENSOR_TOPICS + PLAN_TOPICS))  # for /diagnostics
        self._plans = PlanIntake(tuple(t.name for t in PLAN_TOPICS), TOPIC_PLAN_JOINT_TRAJECTORY.name)
        self._target_ref: ReferenceTrajectory | None = None
        self._conflicting_ref: ReferenceTrajectory | None = None  # newest plan refused for its trunk model
        self._refused_ref: ReferenceTrajectory | None = None  # the target plan last refused (logged once)
        self._splice = SpliceStats()  # plan updates (heeltoe_controller.splice)
        self._pending_update: PlanUpdate | None = None  # checked off the tick, offered at the next tick
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="controller-prepare")
        self._prep = Preparation(self._worker.submit)  # gains and grids off the tick, one job at a time
        self._last_state = self.ctrl.state
        self._start_requested = False
        self._step_watch = StepWatch(StepMonitor(self._robot, params.step_config(self._get, {})))
        self._step_monitor = self._step_watch.monitor

        # ---- graph -----------------------------------------------------------------------------
        self._pub_cmd = self.create_publisher(JointState, TOPIC_JOINT_COMMANDS.name, qos_profile(TOPIC_JOINT_COMMANDS))
        self._pub_zmp = self.create_publisher(PointStamped, TOPIC_ZMP_MEASURED.name, qos_profile(TOPIC_ZMP_MEASURED))
        self._pub_est = self.create_publisher(Odometry, TOPIC_CONTROLLER_ODOM.name, qos_profile(TOPIC_CONTROLLER_ODOM))
        self._pub_ref = self.create_publisher(PointStamped, TOPIC_ZMP_REFERENCE.name, qos_profile(TOPIC_ZMP_REFERENCE))
        self._pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS.name, qos_profile(TOPIC_DIAGNOSTICS))
        self._pub_step = self.create_publisher(PointStamped, TOPIC_STEP_REQUEST.name, qos_profile(TOPIC_STEP_REQUEST))
        self.create_subscription(JointState, TOPIC_JOINT_STATES.name, self._on_joint_states, qos_profile(TOPIC_JOINT_STATES))
        self.create_subscription(WrenchStamped, TOPIC_L_ANKLE_FT.name, self._on_wrench_l, qos_profile(TOPIC_L_ANKLE_FT))
        self.create_subscription(WrenchStamped, TOPIC_R_ANKLE_FT.name, self._on_wrench_r, qos_profile(TOPIC_R_ANKLE_FT))
        self.create_subscription(Imu, TOPIC_IMU.name, self._on_imu, qos_profile(TOPIC_IMU))
        self.create_subscription(Odometry, TOPIC_ODOM.name, self._on_odom, qos_profile(TOPIC_ODOM))
        self.create_subscription(JointTrajectory, TOPIC_PLAN_JOINT_TRAJECTORY.name,
                                 lambda m: self._on_plan(TOPIC_PLAN_JOINT_TRAJECTORY.name, m),
                                 qos_profile(TOPIC_PLAN_JOINT_TRAJECTORY))
        self.create_subscription(Path, TOPIC_PLAN_ZMP.name, lambda m: self._on_plan(TOPIC_PLAN_ZMP.name, m),
                                 qos_profile(TOPIC_PLAN_ZMP))
        self.create_subscription(Path, TOPIC_PLAN_COM.name, lambda m: self._on_plan(TOPIC_PLAN_COM.name, m),
                                 qos_profile(TOPIC_PLAN_COM))
        self.create_service(Trigger, SERVICE_START, self._on_start)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._parameters_set)
        enforce_parameter_types(self)
        self._timer = self.create_timer(self._config.dt, self._on_timer)
        self._timer_period = self._config.dt
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"controller ready: {self._config.rate_hz:g} Hz, preview {self._config.preview_time:g} s "
            f"({self._config.preview_steps} steps), gains in {self.ctrl.prepared.synthesis_ms:.2f} ms, "
            f"use_sim_time={self.get_parameter('use_sim_time').value}"
        )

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
            self._autostart = bool(self.get_parameter("autostart").value)
        if "start_delay" in names:
            self._start_delay = float(self.get_parameter("start_delay").value)
        if names & set(params.STEP_PARAMETERS):
            self._step_monitor.config = params.step_config(self._get, {})
        tuned = names & (set(params.TUNABLE) | set(params.CONFIG_STEP_PARAMETERS))
        if tuned:
            self._config = params.config_from(self._get, {})
            pending = self._conflicting_ref
            if pending is not None and not plan_model_conflict(self._config, pending):
                self._target_ref = pending  # the newest plan, refused for its trunk model, fits now
                self._conflicting_ref = None
                self._n.plan_error = ""
            self.get_logger().info(f"parameters changed ({', '.join(sorted(tuned))}): new gains on the worker")
            self._sync()

    # ---- worker synchronisation --------------------------------------------------------------------
    def _sync(self) -> None:
        """Bring the controller to (target config, target plan) -- computed off the tick."""
        ctrl = self.ctrl
        upd = self._pending_update
        if upd is not None:  # between two ticks: splice a checked plan update in, or refuse it (counted)
            self._pending_update = None
            if offer(ctrl, upd, self._splice):
                self._target_ref = upd.prepared.reference
                self._refused_ref = None
                self.get_logger().info(
                    f"plan update {upd.seq} spliced in at t = {upd.splice_time:.3f} s (plan tick {upd.splice_tick})"
                )
            else:
                self.get_logger().warning(f"plan update {upd.seq} refused: {self._splice.last_reason}")
            self._publish_diagnostics()  # the planner follows which plan runs (plan_seq, walk_start_s)
        target = self._target_ref
        want_ref, why = wanted_reference(ctrl, target)
        if why is not None and self._refused_ref is not target:  # once per plan (and counted)
            self._refused_ref = target
            self._n.plans_refused += 1
            self.get_logger().warning(f"a new plan arrived {why}: refused until {refused_until(ctrl.state, why)}")
        key = (self._config, want_ref)
        if ctrl.config == key[0] and ctrl.reference is key[1]:
            return
        job = self._prep.poll(key, ctrl.prepare)
        if job is None:
            return
        try:
            prepared = job.result()
        except Exception as err:  # noqa: BLE001 - a plan/config the controller cannot use
            self.get_logger().error(f"preparing the controller failed: {err}")
            self._n.plan_error = str(err)
            if key[1] is self._target_ref and key[1] is not ctrl.reference:
                self._target_ref = ctrl.reference
            return
        try:
            if prepared.reference is not ctrl.reference:
                ctrl.set_reference(prepared)
                self._n.plans_taken += 1
                self._refused_ref = None
                self.get_logger().info(
                    f"plan taken: {prepared.reference.t.size if prepared.reference else 0} samples, "
                    f"{prepared.reference.duration if prepared.reference else 0:.2f} s"
                )
            else:
                ctrl.apply(prepared)
            self._apply_rate(prepared.config)
        except ControllerError as err:
            self.get_logger().warning(str(err))

    def _apply_rate(self, config: ControllerConfig) -> None:
        if abs(config.dt - self._timer_period) > 1e-12:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(config.dt, self._on_timer)
            self._timer_period = config.dt

    # ---- plan --------------------------------------------------------------------------------------
    def _on_plan(self, topic: str, msg: Any) -> None:
        msgs = self._plans.offer(topic, msg)
        if msgs is not None:
            fut = self._worker.submit(self._build_reference, msgs)
            fut.add_done_callback(self._plan_built)

    def _build_reference(self, msgs: dict[str, Any]) -> ReferenceTrajectory:
        """Worker thread: messages -> ReferenceTrajectory (and its control grid)."""

        names = tuple(t.name for t in PLAN_TOPICS)
        ref = reference_from_messages(self._robot, self.ctrl.kinematics, msgs, names, self._n.dropped)
        why = plan_model_conflict(self._config, ref)
        if why:
            self._conflicting_ref = ref  # taken if plan_zmp_model is changed to fit it
            raise ControllerError(why)
        self._conflicting_ref = None
        if ref.splice_time is not None and self.ctrl.state != "IDLE":
            # a plan update: checked here, off the tick, and offered at the next tick (_sync)
            try:
                refused = update_refusal(self.ctrl.state, ref.plan_seq)
                if refused is not None:
                    raise refused
                self._pending_update = prepare_update(self.ctrl, ref, ref.splice_time, seq=ref.plan_seq or 0)
            except SpliceRefused as err:
                self._splice.received += 1
                self._splice.count(err)
                self.get_logger().warning(f"plan update refused ({err.kind}): {err}")
            return ref
        self.ctrl.prepare(self._config, ref)  # fills the reference's grid cache off the tick
        return ref

    def _plan_built(self, fut: Future[ReferenceTrajectory]) -> None:
        """Worker thread: publish the new target plan (one reference assignment)."""
        try:
            ref = fut.result()
            if ref.splice_time is None or self.ctrl.state == "IDLE":
                self._target_ref = ref  # (an update is spliced in by _sync, or dropped)
            self._n.plan_error = ""
        except MessageError as err:
            self._n.plan_error = f"plan dropped: {err}"
        except Exception as err:  # noqa: BLE001 - reported, the old plan stays
            self._n.plan_error = f"plan refused: {err}"
        if self._n.plan_error:
            self._n.plans_rejected += 1  # an unusable plan (topics that disagree, malformed, ...)
            self.get_logger().error(self._n.plan_error)

    # ---- sensors -------------------------------------------------------------------------------------
    def _store(self, topic: str, stamp: Any, sample: Any, tag: str | None = None) -> None:
        ns = stamp_ns(stamp)
        sets = self._sets
        js = topic == TOPIC_JOINT_STATES.name
        new_episode = False
        if js:
            self._lockstep.half_period_ns = 0.5 * self._timer_period * 1e9
            verdict = self._lockstep.classify(ns, tag)
            if verdict is Verdict.DUPLICATE:
                cached = self._lockstep.cached(ns)
                if cached is not None:  # a re-send of the tick answered last: the same answer again
                    self._lockstep.note(verdict, tag)
                    self._publish(self._pub_cmd, cached)
                    return
            elif verdict is Verdict.STALE:  # an older observation of this episode (a late duplicate)
                self._lockstep.note(verdict, tag)
                return
            self._lockstep.note(verdict, tag)
            new_episode = verdict is Verdict.NEW_EPISODE and tag is not None
            sets.joint_state_seen(ns)
        elif sets.in_old_episode(ns, self._timer_period):
            return  # in flight from before a sim reset: dropped
        older = sets.is_older(ns, self._timer_period)
        if new_episode or (older and js):
            # Only the message that closes a tick (/joint_states, published last) starts a new
            # episode (a sim reset).  An older message of another topic is kept aside -- it may
            # be the start of the new episode's first set -- but it is not taken as fresh data,
            # so one late message neither aborts a walk nor trips the freshness check.
            self._time_reset(ns)
            older = False
        entry = sets.add(topic, ns, stamp, sample, joint_states=js, fresh=not older)
        if sets.is_new(ns, self._timer_period):
            if len(entry) == len(SENSOR_TOPICS):
                self._tick(ns)
            elif js and self.ctrl.state == "FAULT":
                self._answer_held(ns)  # FAULT: hold, but answer the tick so a lockstep sim steps on

    def _time_reset(self, ns: int) -> None:
        """Stamps went back (a sim reset): a new episode -- forget the old stamps, back to IDLE."""
        self._n.time_resets += 1
        self.get_logger().warning(
            f"observation time went back to {ns * 1e-9:.3f} s (last answered "
            f"{(self._sets.last_answered_ns or 0) * 1e-9:.3f} s): new episode, controller reset to IDLE"
        )
        self._sets.new_episode(ns)
        self._lockstep.forget()
        self._pending_tick = False
        self._start_requested = False
        # the episode began with this observation (the sim's first tick after its reset): the
        # start delay counts from it, not from the first tick this node answers (held FAULT
        # answers or a late set could make that a few ticks later: the walk started 45 ms late)
        self._episode_t0 = ns * 1e-9
        self.ctrl.reset()
        self._step_monitor.reset()
        self._check_state_change()

    def _drop(self, topic: str, err: Exception) -> None:
        self._n.dropped[topic] += 1
        self.get_logger().warning(f"dropped a {topic} message: {err}", throttle_duration_sec=1.0)

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            s = joint_state_to_arrays(msg, JOINT_NAMES)
        except MessageError as err:
            return self._drop(TOPIC_JOINT_STATES.name, err)
        self._store(TOPIC_JOINT_STATES.name, msg.header.stamp, s, parse_episode(msg.header.frame_id))

    def _on_wrench(self, spec: Any, msg: WrenchStamped) -> None:
        try:
            w = wrench_to_arrays(msg, spec.frame_id)
        except MessageError as err:
            return self._drop(spec.name, err)
        self._store(spec.name, msg.header.stamp, w)

    def _on_wrench_l(self, msg: WrenchStamped) -> None:
        self._on_wrench(TOPIC_L_ANKLE_FT, msg)

    def _on_wrench_r(self, msg: WrenchStamped) -> None:
        self._on_wrench(TOPIC_R_ANKLE_FT, msg)

    def _on_imu(self, msg: Imu) -> None:
        try:
            s = imu_to_arrays(msg)
        except MessageError as err:
            return self._drop(TOPIC_IMU.name, err)
        self._store(TOPIC_IMU.name, msg.header.stamp, s)

    def _on_odom(self, msg: Odometry) -> None:
        try:
            s = odometry_to_arrays(msg)
        except MessageError as err:
            return self._drop(TOPIC_ODOM.name, err)
        self._store(TOPIC_ODOM.name, msg.header.stamp, s)

    # ---- ticks ---------------------------------------------------------------------------------------
    def _on_timer(self) -> None:
        """Tick due: answer the newest complete new set, else defer; check freshness."""
        now = self.get_clock().now().nanoseconds * 1e-9
        self._sync()
        stale = self._stale_topics(now)
        if stale:
            reason = stale_reason(stale, self._config.sensor_timeout)
            self._n.fault_reason = reason
            self.ctrl.set_fault(reason, now)
            self._check_state_change()
            return
        if self.ctrl.state == "FAULT":
            self.ctrl.clear_fault(now)
            self._n.fault_reason = ""
            self._check_state_change()
        complete = self._sets.complete_new(len(SENSOR_TOPICS), self._timer_period)
        if complete:
            self._tick(max(complete))
        else:
            # the set is not complete yet (in lockstep the /clock that fires this timer arrives
            # before the sensor messages of its tick): the tick is answered when the set
            # completes; a tick never answered shows up as a gap in the answered stamps (_tick)
            self._pending_tick = True

    def _stale_topics(self, now: float) -> list[tuple[str, float]]:
        return stale_topics(self._sets.last_stamp, SENSOR_NAMES, now, self._config.sensor_timeout)

    def _tick(self, ns: int) -> None:
        if not self.context.ok():
            return
        self._sync()
        entry, stamp = self._sets.take(ns)
        t = ns * 1e-9
        self._n.missed += self._sets.answer(ns, self._timer_period)
        self._pending_tick = False
        if self.ctrl.state == "FAULT":
            self.ctrl.clear_fault(t)
            self._n.fault_reason = ""
        autostart = autostart_now(self._autostart, self.ctrl.state, self.ctrl.reference, self._target_ref)
        if self._episode_t0 is None:
            self._episode_t0 = t
        due = start_due(t, self._episode_t0, self._start_delay, self.ctrl.approach_remaining)
        if (self._start_requested or autostart) and due:
            self._start_requested = False
            try:
                self.ctrl.start(t)  # plan time 0 = this tick
                self._step_monitor.reset()
                self.get_logger().info(f"{'autostart' if autostart else 'start'}: walking from t = {t:.3f} s")
            except ControllerError as err:
                self.get_logger().warning(f"start refused: {err}")
        obs = observation_from(entry, t, *SENSOR_NAMES)
        tic = time.perf_counter()
        out = self.ctrl.update(obs, t)
        self._n.tick_us.append((time.perf_counter() - tic) * 1e6)
        self._n.ticks += 1
        self._publish_command(ns, stamp, out.command)
        if out.zmp_measured is not None:
            self._publish(self._pub_zmp, point_stamped(t, (out.zmp_measured[0], out.zmp_measured[1], 0.0)))
        self._publish(self._pub_ref, point_stamped(t, (out.zmp_reference[0], out.zmp_reference[1], 0.0)))
        self._publish_estimate(t)
        self._n.last_error = out.zmp_error
        req = self._step_watch.update(self.ctrl, obs.base_linear_velocity, out, t)  # after the command is out
        if req is not None:
            self._publish(self._pub_step, point_stamped(t, (float(req.displacement[0]), float(req.displacement[1]), 0.0)))
            self.get_logger().warning(request_message(req))
        self._check_state_change()

    def _publish_estimate(self, t: float) -> None:
        """The trunk state estimator's pose (and finite-difference twist) as ``/heeltoe_controller/odom``."""
        est = self.ctrl.estimator
        if est is None or est.R is None:
            return
        self._n.est_us.append(est.last_us)
        self._publish(self._pub_est, arrays_to_odometry(t, est.p, quat_from_rotation(est.R), est.v, est.w))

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
        msg.header.frame_id = self._lockstep.episode or ""  # the episode of the observation answered
        self._lockstep.answered(ns, msg)
        msg.name = list(JOINT_NAMES)
        msg.position = cmd.position.tolist()
        msg.velocity = cmd.velocity.tolist()
        self._publish(self._pub_cmd, msg)

    def _answer_held(self, ns: int) -> None:
        """Answer the observation stamped ``ns`` with the held command (FAULT)."""
        stamp = self._sets.stamps.get(ns)
        if stamp is None:
            return
        self._sets.last_answered_ns = ns
        self._pending_tick = False
        self._publish_command(ns, stamp, self.ctrl.held_command())

    # ---- service ----------------------------------------------------------------------------------------
    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._sync()
        now = self.get_clock().now().nanoseconds * 1e-9
        fresh = bool(self._sets.last_stamp) and not self._stale_topics(now)
        response.success, response.message = start_answer(self.ctrl.reference is not None, fresh, self._n.fault_reason,
                                                           self.ctrl.state, now, self._episode_t0, self._start_delay)
        if response.success:
            self._start_requested = True  # taken by the next tick: plan time 0 = its stamp
        return response

    # ---- diagnostics ---------------------------------------------------------------------------------------
    def _check_state_change(self) -> None:
        if self.ctrl.state != self._last_state:
            self.get_logger().info(f"state {self._last_state} -> {self.ctrl.state}")
            self._last_state = self.ctrl.state
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        self._sync()
        values = diagnostic_values(self.ctrl, self._n, self._splice, self._step_monitor, self._lockstep, self._target_ref)
        level, msg = diagnostic_level(values, bool(self._sets.last_stamp), self.ctrl.reference is not None)
        self._publish(self._pub_diag, make_diagnostics(self, DIAG_LEVELS[level], msg, values))


def parameter_names() -> tuple[str, ...]:
    """Every parameter name the controller node has (its declarations, rclpy's and heeltoe's)."""
    return declared_names(ControllerNode._declare_parameters)


def main() -> None:
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    main_wrapper(ControllerNode)


if __name__ == "__main__":
    main()
