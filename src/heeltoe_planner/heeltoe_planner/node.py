"""ROS 2 node ``heeltoe_planner``: publishes the walk plan of :func:`heeltoe_planner.plan.make_plan`.

Topics (latched, contract QoS): ``/heeltoe_planner/joint_trajectory`` (12 joints, positions +
velocities, time_from_start = plan time), ``/heeltoe_planner/zmp_reference`` and
``/heeltoe_planner/com_reference`` (nav_msgs/Path in ``odom``, each pose stamped with its sample
time; the COM path carries the trunk pose), ``/heeltoe_planner/footsteps`` (MarkerArray:
footprints, support polygons, ZMP), all four from the same plan, at start and after every
accepted parameter change; ``/diagnostics`` at 1 Hz (steady clock) and on every change.

``/goal_pose`` (geometry_msgs/PoseStamped in ``odom``, issue #14 foundation): a valid goal is
planned as a footstep walk from where the robot stands -- the stand pose at the odom origin
before the first walk, the last footsteps of the plan the controller ran once it is done with
it (``DONE``) -- (turn towards it, walk, turn to its heading, stop;
:mod:`heeltoe_planner.commands`, :mod:`heeltoe_planner.turning`) and published like any plan
(the controller takes it while idle: before the walk starts or after a reset; after a finished
walk the planner asks ``/heeltoe_controller/start``; a goal that came while the walk was
closing is walked from where it ends); later parameter changes replan that goal.  A malformed goal (NaN, non-unit or tilted
quaternion, another frame) or one the planner can't walk is refused with the reason in the log
and counted in ``/diagnostics`` (``goals_refused``, ``last_goal_refusal``); the plan stays.

Online walking (issue #14, :mod:`heeltoe_planner.online`): ``/cmd_vel`` (geometry_msgs/
TwistStamped in ``base_link``; ``cmd_vel_stamped:=false``: Twist, stamped on receipt) is validated
(NaN / huge: dropped, ``cmd_vel_dropped``; older than ``cmd_vel_timeout``: zero, ``cmd_vel_stale``).
A timer on the node clock (``ONLINE_PERIOD``) follows the controller through its ``/diagnostics``
(``state``, ``walk_start_s``, ``plan_seq``: which of the plans published here it runs, at which
plan time τ) and hands the worker thread one job at a time -- never the executor, never a
control tick (a changed command or a goal while walking runs the same check at once, without
waiting for the timer): from rest, a non-zero command plans ``horizon_steps`` steps of it and the steps to
rest from where the last walk ended (published as a new plan; the planner asks
``/heeltoe_controller/start`` once the controller holds it); while walking, an update continuing
the running plan at its first step boundary ``replan_lead_time`` after τ
(:mod:`heeltoe_planner.continuation`), whenever the command changed or the walk passed the last
update's splice (the horizon recedes one step per step); a zero command gives the steps to rest.
A goal or a parameter change while walking is planned the same way, from the next planned step
(a change the walk can't continue with, e.g. its timing, makes a new plan the controller takes
when the walk is done).  Every plan names its sequence number (and an update its splice time) in
the joint trajectory's frame_id (:mod:`heeltoe_msgs_py.plan_id`); ``/diagnostics`` adds ``mode``,
``updates_published``, ``update_errors``, ``updates_dropped_late`` (planned too slowly to splice in
time: planned again), ``controller_plan_seq`` and ``replan_ms_p50/_p99``
(command received -> its plan published).  An update's messages reuse the running plan's point
objects for the samples both share (:func:`heeltoe_planner.plan_topics.plan_messages`' ``base``): building them is what cost
most of an update (50-120 ms for a 1900-sample plan against 9-20 ms of planning, 2026-12-25).

Push recovery by stepping (issue #15, :mod:`heeltoe_planner.step_adjust`):
``/heeltoe_controller/step_request`` (geometry_msgs/PointStamped in ``odom``: move the next free
footstep by point.x, point.y [m], asked at sim time header.stamp) while walking is answered with a
plan update continuing the running plan at its first step boundary ``RECOVERY_LEAD`` after the
request, the first new footstep moved within the legs' limits and the rest as planned (the walk
returns to its path); it goes before any other online job and is sent if it still splices
``RECOVERY_MARGIN`` ahead of the walk.  ``/diagnostics``: ``step_requests``,
``recovery_updates``, ``recovery_errors``, ``last_recovery``.

Parameters: the planner's of the contract (walking parameters of :class:`WalkParams` with their
ranges, ``heel_toe``, ``ik_method``, ``robot_config`` read-only) plus ``max_foot_pitch`` [rad]
(limit of the toe-off / heel-strike pitch, 0 = eq. 4.1 unlimited), ``swing_height`` [m], and the
trunk model: ``whole_body_iterations`` (0 = the thesis' three-mass trunk), ``lateral_omega``
[rad/s] (0 = the default lateral ZMP design, π/t_s = the thesis') and ``rest_correction``.  The
joint trajectory's ``header.frame_id`` names the trunk model of the plan (``whole_body`` |
``three_mass``).
A change is validated in the on-set callback -- new :class:`WalkParams`, then a complete
analytic-IK plan without the whole-body check (~20 ms), so an infeasible geometry is refused
with the planner's reason (naming the parameter and the limit) and the old plan stays
published; the accepted change is planned again with the chosen ``ik_method`` on a worker
thread, off the executor, and published atomically.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from heeltoe_msgs_py import diagnostics as dg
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
    NODE_CONTROLLER,
    NODE_PLANNER,
    SERVICE_START,
    TOPIC_CMD_VEL,
    TOPIC_DIAGNOSTICS,
    TOPIC_GOAL_POSE,
    TOPIC_PLAN_COM,
    TOPIC_PLAN_FOOTSTEPS,
    TOPIC_PLAN_JOINT_TRAJECTORY,
    TOPIC_PLAN_ZMP,
    TOPIC_STEP_REQUEST,
)
from heeltoe_msgs_py.parameter_names import declared_names
from heeltoe_msgs_py.robot import default_robot_config_path, load_robot
from heeltoe_planner.params import IK_METHODS, RANGES, PlanningError, WalkParams
from heeltoe_planner.plan import MAX_FOOT_PITCH, WHOLE_BODY_ITERATIONS, Plan, make_plan
from heeltoe_planner.plan_topics import plan_messages
from heeltoe_planner.swing import SWING_HEIGHT

WALK_FIELDS = tuple(RANGES) + ("heel_toe", "ik_method")
EXTRA_RANGES = {
    "max_foot_pitch": (0.0, 1.5, "rad", "limit of the toe-off / heel-strike foot pitch (0: eq. 4.1 unlimited)"),
    "swing_height": (0.0, 0.2, "m", "lift of the swing foot above the line between its end poses"),
    "lateral_omega": (0.0, 100.0, "rad/s", "ω3 of the lateral ZMP, eq. 3.19 (0: the default design; π/t_s: the "
                      "thesis' design with the appendix-A correction); must lie below π/t_ds"),
}
MODEL_OPTIONS = ("whole_body_iterations", "rest_correction")  # the trunk model (0 / false: the thesis')
PLAN_FIELDS = (*WALK_FIELDS, *EXTRA_RANGES, *MODEL_OPTIONS)
ONLINE_PERIOD = 0.05  # [s] node clock: how often the online walk checks whether to plan (issue #14)
PLANS_KEPT = 8  # published plans remembered by sequence number (the controller may run an older one)


class PlannerNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__(NODE_PLANNER)
        if "use_sim_time" not in getattr(self, "_parameter_overrides", {}):  # contract: sim time by default
            self.set_parameters([Parameter("use_sim_time", value=True)])
        self._declare_parameters()
        check_parameter_overrides(self)  # an undeclared name: the node exits 2 before it plans
        self.robot = load_robot(self.get_parameter("robot_config").value or None)
        self._set_up()

    def _declare_parameters(self) -> None:
        """Declare every planner parameter (also run by :func:`parameter_names`, on a recorder)."""
        d = WalkParams()
        for name, (lo, hi, unit, desc) in RANGES.items():
            text = f"{desc} [{unit}]" if unit else desc
            if name == "n_steps":
                self.declare_parameter(name, int(d.n_steps), int_descriptor(text, int(lo), int(hi)))
            else:
                self.declare_parameter(name, float(getattr(d, name)), float_descriptor(text, lo, hi))
        self.declare_parameter("heel_toe", d.heel_toe, bool_descriptor("true: heel-toe walking; false: flat-foot baseline"))
        self.declare_parameter(
            "ik_method", d.ik_method, string_descriptor("leg inverse kinematics (thesis 6.4)", choices=IK_METHODS)
        )
        for name, (lo, hi, unit, desc) in EXTRA_RANGES.items():
            default = {"max_foot_pitch": MAX_FOOT_PITCH, "swing_height": SWING_HEIGHT}.get(name, 0.0)
            self.declare_parameter(name, float(default), float_descriptor(f"{desc} [{unit}]", lo, hi))
        self.declare_parameter("whole_body_iterations", WHOLE_BODY_ITERATIONS, int_descriptor(
            "passes of the whole-body ZMP correction of the trunk (0: the thesis' three-mass trunk)", 0, 10))
        self.declare_parameter("rest_correction", True, bool_descriptor(
            "start/end rest correction of the trunk BVP (false: the thesis' plain boundary values)"))
        self.declare_parameter(
            "robot_config",
            str(default_robot_config_path()),
            string_descriptor("robot description YAML (read-only)", read_only=True),
        )
        # online walking (issue #14): /cmd_vel, receding horizon
        from heeltoe_planner.commands import CMD_VEL_TIMEOUT
        from heeltoe_planner.online import HORIZON_STEPS, LEAD_TIME

        self.declare_parameter("cmd_vel_stamped", True, bool_descriptor(
            "/cmd_vel is geometry_msgs/TwistStamped (false: geometry_msgs/Twist, stamped on receipt; read-only)",
            read_only=True))
        self.declare_parameter("cmd_vel_timeout", CMD_VEL_TIMEOUT, float_descriptor(
            "a velocity command older than this counts as zero (the robot finishes its step and stands) [s]", 0.01, 10.0))
        self.declare_parameter("horizon_steps", HORIZON_STEPS, int_descriptor(
            "footsteps of a velocity command planned ahead of each splice (then the steps to rest)", 1, 20))
        self.declare_parameter("replan_lead_time", LEAD_TIME, float_descriptor(
            "a plan update splices in at the first step boundary at least this far ahead of the walk [s]", 0.0, 5.0))
        self.declare_parameter("initial_plan", True, bool_descriptor(
            "publish the fixed walk of the parameters at start (false: nothing until a command or goal; read-only)",
            read_only=True))

    def _set_up(self) -> None:
        """The rest of the start-up: kinematics, publishers, the first plan, the worker."""
        from heeltoe_planner.inverse_kinematics import make_ik
        from heeltoe_planner.kinematics import RobotKinematics

        self.kin = RobotKinematics(self.robot)
        self.analytic_ik = make_ik("analytic", self.robot)

        self.pub_traj = self.create_publisher(
            JointTrajectory, TOPIC_PLAN_JOINT_TRAJECTORY.name, qos_profile(TOPIC_PLAN_JOINT_TRAJECTORY)
        )
        self.pub_zmp = self.create_publisher(Path, TOPIC_PLAN_ZMP.name, qos_profile(TOPIC_PLAN_ZMP))
        self.pub_com = self.create_publisher(Path, TOPIC_PLAN_COM.name, qos_profile(TOPIC_PLAN_COM))
        self.pub_markers = self.create_publisher(MarkerArray, TOPIC_PLAN_FOOTSTEPS.name, qos_profile(TOPIC_PLAN_FOOTSTEPS))
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS.name, qos_profile(TOPIC_DIAGNOSTICS))

        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._pending: tuple[WalkParams, dict[str, float]] | None = None
        self._stop = False
        self._plan: Plan | None = None
        self._plans_published = 0
        self._refused = 0
        self._last_refusal = ""
        self._last_error = ""
        self._planning = False
        self._goal: tuple[float, float, float] | None = None  # active /goal_pose (x, y, yaw) in odom
        self._goals_received = 0
        self._goals_refused = 0
        self._last_goal_refusal = ""

        params, extra = self._current({})  # raises (node exits with the reason) if the start values are bad
        self._pending = (params, extra) if self.get_parameter("initial_plan").value else None
        # online walking (issue #14): the plans published by sequence number and what each was for,
        # the controller's view (state, walk start, the plan it runs), the command
        from heeltoe_planner.online import Intent, RecedingHorizon

        self._Intent = Intent
        self._rh = RecedingHorizon(
            self.robot, horizon_steps=int(self.get_parameter("horizon_steps").value),
            lead_time=float(self.get_parameter("replan_lead_time").value), kinematics=self.kin,
        )
        self._published: dict[int, tuple[Plan, Any]] = {}  # seq -> (plan, intent)
        self._published_msgs: dict[int, tuple[Plan, Any]] = {}  # seq -> (plan, its messages): plan_messages' base
        self._mode = "params"  # what the walk follows: params | goal | cmd
        self._ctrl_state = ""
        self._ctrl_walk_start: float | None = None
        self._ctrl_seq: int | None = None
        self._online_job: tuple[Any, ...] | None = None
        self._awaiting: tuple[int, float] | None = None  # (seq, splice time) of the last update published
        self._cmd: tuple[float, float, float] | None = None
        self._cmd_stamp = 0.0  # [s] node clock
        self._cmd_received = 0
        self._cmd_dropped = 0
        self._cmd_stale = 0
        self._last_cmd_drop = ""
        self._updates_published = 0
        self._update_errors = 0
        self._updates_dropped_late = 0  # updates planned too slowly to be sent (online.SPLICE_MARGIN)
        self._last_update_error = ""
        self._replan_ms: list[float] = []
        self._cmd_time: float | None = None  # wall time of the command the next plan answers
        self._step_request: tuple[float, tuple[float, float]] | None = None  # (sim time, d) not planned yet
        self._step_requests = 0
        self._recovery_updates = 0
        self._recovery_errors = 0
        self._last_recovery = ""
        self._start_asked: int | None = None  # the plan whose walk the planner asked the controller to start
        self._goal_after_close: tuple[Any, Any] | None = None  # (goal, plan seq) planned from rest after a walk closed
        self._goal_start_seq: int | None = None  # a goal walk planned from where the last walk ended: to start
        self._start_client = self.create_client(Trigger, SERVICE_START)
        self._worker = threading.Thread(target=self._run_worker, name="heeltoe-planner-worker", daemon=True)
        self._worker.start()
        self.create_subscription(PoseStamped, TOPIC_GOAL_POSE.name, self._on_goal, qos_profile(TOPIC_GOAL_POSE))
        if self.get_parameter("cmd_vel_stamped").value:
            self.create_subscription(TwistStamped, TOPIC_CMD_VEL.name, self._on_cmd_vel, qos_profile(TOPIC_CMD_VEL))
        else:
            self.create_subscription(Twist, TOPIC_CMD_VEL.name, self._on_cmd_vel, qos_profile(TOPIC_CMD_VEL))
        self.create_subscription(PointStamped, TOPIC_STEP_REQUEST.name, self._on_step_request,
                                 qos_profile(TOPIC_STEP_REQUEST))
        self.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS.name, self._on_diagnostics,
                                 qos_profile(TOPIC_DIAGNOSTICS))
        self.create_timer(ONLINE_PERIOD, self._online_check)  # node clock (sim time)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._accepted)
        enforce_parameter_types(self)
        self.create_timer(1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"planning {params} with robot {self.robot.source}")

    # ---- parameters ---------------------------------------------------------------------------
    def _current(self, changes: dict[str, Any]) -> tuple[WalkParams, dict[str, float]]:
        """WalkParams and the extra planner options from the current values with ``changes`` applied."""
        values = {n: changes.get(n, self.get_parameter(n).value) for n in WALK_FIELDS}
        extra: dict[str, Any] = {n: float(changes.get(n, self.get_parameter(n).value)) for n in EXTRA_RANGES}
        for n in MODEL_OPTIONS:
            extra[n] = changes.get(n, self.get_parameter(n).value)
        return WalkParams(**values), extra

    @staticmethod
    def _options(extra: dict[str, Any], validating: bool = False) -> dict[str, Any]:
        pitch = extra["max_foot_pitch"]
        omega = extra["lateral_omega"]
        out = {
            "max_foot_pitch": pitch if pitch > 0.0 else None,
            "swing_height": extra["swing_height"],
            "lateral_omega": omega if omega > 0.0 else None,
            "rest_correction": bool(extra["rest_correction"]),
        }
        if not validating:
            out["whole_body_iterations"] = int(extra["whole_body_iterations"])
        return out

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters if p.name in PLAN_FIELDS}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            params, extra = self._current(changes)
            make_plan(params, self.robot, whole_body=False, kinematics=self.kin, ik=self.analytic_ik,
                      **self._options(extra, validating=True))
        except PlanningError as err:
            what = ", ".join(f"{k} = {v}" for k, v in changes.items())
            text = str(err)
            reason = text if all(k in text for k in changes) else f"{what}: {text}"
            with self._lock:
                self._refused += 1
                self._last_refusal = reason
            self.get_logger().warning(f"refused {changes}: {err}")
            return SetParametersResult(successful=False, reason=reason)
        except Exception as err:  # noqa: BLE001 - never let a planner bug take the node down
            return SetParametersResult(successful=False, reason=f"planner error: {err!r}")
        return SetParametersResult(successful=True)

    def _accepted(self, parameters: list[Parameter]) -> None:
        names = {p.name for p in parameters}
        if names & {"horizon_steps", "replan_lead_time"}:
            with self._lock:
                self._rh.horizon_steps = int(self.get_parameter("horizon_steps").value)
                self._rh.lead_time = float(self.get_parameter("replan_lead_time").value)
        if not any(p.name in PLAN_FIELDS for p in parameters):
            return
        params, extra = self._current({})
        if self._walking():  # from the next planned step: an update (_online_check); a full plan if it can't
            self.get_logger().info("parameter change while walking: it takes effect from the next planned step")
            return
        with self._wake:
            self._pending = (params, extra)
            self._wake.notify_all()

    # ---- online walking (issue #14) -----------------------------------------------------------
    def _walking(self) -> bool:
        """The controller walks a plan this planner published (its /diagnostics)."""
        with self._lock:
            return self._ctrl_state == "WALKING" and self._ctrl_seq in self._published and self._ctrl_walk_start is not None

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if not st.name.endswith(NODE_CONTROLLER):
                continue
            v = {kv.key: kv.value for kv in st.values}
            try:
                seq = int(v["plan_seq"]) if v.get("plan_seq", "n/a") != "n/a" else None
                t0 = float(v["walk_start_s"]) if v.get("walk_start_s", "n/a") != "n/a" else None
            except ValueError:
                continue
            with self._lock:
                self._ctrl_state = str(v.get(dg.STATE, ""))
                self._ctrl_seq, self._ctrl_walk_start = seq, t0

    def _on_step_request(self, msg: PointStamped) -> None:
        """/heeltoe_controller/step_request: kept (the newest one) for the online timer."""
        import math

        d = (float(msg.point.x), float(msg.point.y))
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        with self._lock:
            self._step_requests += 1
            if not all(math.isfinite(v) for v in d) or (msg.header.frame_id and msg.header.frame_id != "odom"):
                self._recovery_errors += 1
                self._last_recovery = f"step request {d} in frame {msg.header.frame_id!r} dropped (finite, odom)"
                return
            self._step_request = (stamp, d)
        self.get_logger().info(f"step request: move the next footstep by ({d[0]:+.3f}, {d[1]:+.3f}) m")

    def _on_cmd_vel(self, msg: Any) -> None:
        """/cmd_vel: validated (NaN, huge: dropped and counted; stale on arrival: counted, taken as zero)."""
        from heeltoe_planner.commands import command_velocity

        now = self.get_clock().now().nanoseconds * 1e-9
        twist = msg.twist if hasattr(msg, "twist") else msg
        stamp = now
        if hasattr(msg, "header") and (msg.header.stamp.sec or msg.header.stamp.nanosec):
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        timeout = float(self.get_parameter("cmd_vel_timeout").value)
        try:
            raw = (twist.linear.x, twist.linear.y, twist.angular.z)
            cmd = command_velocity(raw, now - stamp, timeout)
        except PlanningError as err:
            with self._lock:
                self._cmd_received += 1
                self._cmd_dropped += 1
                self._last_cmd_drop = str(err)
            self.get_logger().warning(f"/cmd_vel dropped: {err}", throttle_duration_sec=1.0)
            return
        with self._lock:
            self._cmd_received += 1
            if cmd == (0.0, 0.0, 0.0) and any(v != 0.0 for v in raw):
                self._cmd_stale += 1
                self._last_cmd_drop = f"stale: {now - stamp:.3f} s old (cmd_vel_timeout = {timeout} s)"
            changed = self._cmd is None or any(abs(a - b) > 1e-9 for a, b in zip(cmd, self._cmd))
            if changed:
                self._cmd_time = time.perf_counter()
            self._cmd, self._cmd_stamp = cmd, stamp
            self._mode = "cmd"
        if changed:  # plan for it now, not at the next ONLINE_PERIOD (the timer goes on as before)
            self._online_check()

    def _command(self, now: float) -> tuple[float, float, float]:
        """The velocity command in force (zero once older than cmd_vel_timeout)."""
        timeout = float(self.get_parameter("cmd_vel_timeout").value)
        with self._lock:
            cmd, stamp = self._cmd, self._cmd_stamp
        if cmd is None or now - stamp > timeout:
            return (0.0, 0.0, 0.0)
        return cmd

    def _online_check(self) -> None:
        """Timer (node clock): start a walk from rest, or plan the next update (receding horizon);
        the planning itself runs on the worker thread."""
        now = self.get_clock().now().nanoseconds * 1e-9
        params, extra = self._current({})
        with self._lock:
            busy = self._online_job is not None or self._planning
            mode, goal, state, seq, t0 = self._mode, self._goal, self._ctrl_state, self._ctrl_seq, self._ctrl_walk_start
            entry = self._published.get(seq) if seq is not None else None
            awaiting = self._awaiting
            pending_update = self._published.get(awaiting[0]) if awaiting is not None else None
        if busy:
            return
        with self._lock:
            step, self._step_request = self._step_request, None
        if step is not None:
            if state == "WALKING" and entry is not None and t0 is not None:
                if (awaiting is not None and seq is not None and awaiting[0] > seq and now - t0 < awaiting[1]
                        and pending_update is not None):
                    entry = pending_update  # an update not spliced yet: continue that one
                with self._wake:
                    self._online_job = ("step", entry[0], step[0] - t0, entry[1], extra, step[1])
                    self._wake.notify_all()
                return
            with self._lock:
                self._last_recovery = f"step request while {state or 'unknown'}: not walking, ignored"
        cmd = self._command(now)
        with self._lock:
            goal_start = self._goal_start_seq
        if (mode == "goal" and state == "IDLE" and seq is not None and seq == goal_start
                and self._start_asked != seq and self._start_client.service_is_ready()):
            # a goal after a walk: the controller holds its plan; start it (as for a command)
            self._start_asked = seq
            self._start_client.call_async(Trigger.Request())
            self.get_logger().info(f"asked the controller to start the walk to the goal (plan {seq})")
            return
        if mode == "goal" and goal is not None and state == "DONE" and entry is not None:
            with self._lock:
                newest = self._published[max(self._published)] if self._published else None
                pending = self._pending is not None
            if (not pending and newest is not None and not self._Intent("goal", goal, params).same(newest[1])
                    and self._goal_after_close != (goal, seq)):
                self._goal_after_close = (goal, seq)  # once: a failing plan is not retried every period
                # a goal that came while the walk was closing (no step left to replace): walk it
                # from where the robot now stands
                with self._wake:
                    self._pending = (params, extra)
                    self._wake.notify_all()
                return
        if mode == "cmd":
            intent = self._Intent("cmd", cmd, params)
        elif mode == "goal" and goal is not None:
            intent = self._Intent("goal", goal, params)
        else:
            intent = self._Intent("params", None, params)
        if state == "WALKING" and entry is not None and t0 is not None:
            tau = now - t0
            if (awaiting is not None and seq is not None and awaiting[0] > seq and tau < awaiting[1]
                    and pending_update is not None):
                # the last update is not confirmed yet, its splice still ahead: continue that one
                # (up to its splice it is the running plan; if the controller refuses it, the
                # next update continues the running plan again)
                entry = pending_update
            plan, made_for = entry
            splice = plan.summary.get("splice_time_s")
            if self._rh.due(plan, made_for, intent, tau, None if splice is None else float(splice)):
                job: tuple[Any, ...] = ("update", plan, tau, intent, extra)
            else:
                return
        elif mode == "cmd" and state in ("IDLE", "DONE") and not self._rh_is_zero(cmd):
            with self._lock:
                last = self._published.get(seq) if seq is not None else None
                newest = self._published[max(self._published)] if self._published else None
            if (newest is not None and self._Intent("cmd", cmd, params).same(newest[1])
                    and newest[0].summary.get("splice_time_s") is None):
                # that walk is planned: once the controller holds it, ask it to start (no /start
                # from the user; with the controller's autostart it starts by itself anyway)
                newest_seq = max(self._published)
                if state == "IDLE" and seq == newest_seq and self._start_asked != newest_seq \
                        and self._start_client.service_is_ready():
                    self._start_asked = newest_seq
                    self._start_client.call_async(Trigger.Request())
                    self.get_logger().info(f"asked the controller to start the walk of plan {newest_seq}")
                if state == "IDLE" or seq != newest_seq:
                    return  # it waits to be taken (the controller's view may lag) or started
            # from where the last walk ended (the plan the controller ran), else the stand pose
            feet = None if last is None else dict(last[0].gait.phases[-1].feet)
            job = ("rest", cmd, params, extra, feet)
        else:
            return
        with self._wake:
            self._online_job = job
            self._wake.notify_all()

    @staticmethod
    def _rh_is_zero(cmd: tuple[float, float, float]) -> bool:
        from heeltoe_planner.online import is_zero

        return is_zero(cmd)

    def _plan_online(self, job: tuple[Any, ...]) -> tuple[Plan | None, Any]:
        """Worker: an online job -> (plan or None, its intent)."""
        from heeltoe_planner.commands import velocity_footsteps
        from heeltoe_planner.gait import RIGHT
        from heeltoe_planner.turning import plan_footsteps, stand_feet

        if job[0] == "update":
            _, committed, tau, intent, extra = job
            self._rh.plan_kw = self._footstep_options(extra)
            return self._rh.update(committed, tau, intent), intent
        if job[0] == "step":
            from heeltoe_planner.step_adjust import recovery_update

            _, committed, tau, intent, extra, d = job
            plan = recovery_update(committed, tau, d, self.robot, kinematics=self.kin, **self._footstep_options(extra))
            return plan, intent  # planned for the same intent: the online walk goes on from it
        _, cmd, params, extra, feet = job
        start = stand_feet(params) if feet is None else feet
        steps = velocity_footsteps(start, RIGHT, cmd, params, self._rh.horizon_steps, then_rest=True, robot=self.robot)
        if not steps:
            return None, None
        plan = plan_footsteps(steps, params, self.robot, start=start, kinematics=self.kin, **self._footstep_options(extra))
        return plan, self._Intent("cmd", cmd, params)

    def _footstep_options(self, extra: dict[str, Any]) -> dict[str, Any]:
        opts = self._options(extra)
        return {"max_foot_pitch": opts["max_foot_pitch"], "swing_height": opts["swing_height"],
                "whole_body_iterations": opts.get("whole_body_iterations", WHOLE_BODY_ITERATIONS)}

    # ---- goal pose ----------------------------------------------------------------------------
    def _rest_feet(self) -> dict[str, Any] | None:
        """Where the robot stands between walks: the last footsteps of the plan the controller ran
        (its ``plan_seq``) once it is done with it; None before any walk (the stand pose at the
        odom origin) or while a walk is running."""
        with self._lock:
            state, seq = self._ctrl_state, self._ctrl_seq
            entry = self._published.get(seq) if seq is not None else None
        if state != "DONE" or entry is None:
            return None
        return dict(entry[0].gait.phases[-1].feet)

    def _goal_steps(
        self, goal: tuple[float, float, float], params: WalkParams, feet: dict[str, Any] | None = None
    ) -> list[Any]:
        """The footsteps from ``feet`` (default: the stand pose) to ``goal`` (raises PlanningError
        if there are none)."""
        from heeltoe_planner.commands import goal_footsteps
        from heeltoe_planner.gait import RIGHT
        from heeltoe_planner.turning import check_footsteps, stand_feet

        start = stand_feet(params) if feet is None else feet
        steps = goal_footsteps(start, RIGHT, goal, params, robot=self.robot)
        if not steps:
            raise PlanningError(f"goal {goal} is where the robot stands: no step to take")
        check_footsteps(steps, start, params, self.robot)
        return steps

    def _on_goal(self, msg: PoseStamped) -> None:
        from heeltoe_planner.commands import goal_from_pose

        try:
            p, q = msg.pose.position, msg.pose.orientation
            goal = goal_from_pose(msg.header.frame_id, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
            params, extra = self._current({})
            self._goal_steps(goal, params, self._rest_feet())
        except Exception as err:  # noqa: BLE001 - PlanningError, or a planner bug: never take the node down
            reason = str(err) if isinstance(err, PlanningError) else f"planner error: {err!r}"
            with self._lock:
                self._goals_received += 1
                self._goals_refused += 1
                self._last_goal_refusal = reason
            self.get_logger().warning(f"goal refused: {reason}")
            self._publish_diagnostics()
            return
        walking = self._walking()
        with self._wake:
            self._goals_received += 1
            self._goal = goal
            self._mode = "goal"
            if not walking:  # while walking: the goal replaces the old one at the next step (_online_check)
                self._pending = (params, extra)
            self._wake.notify_all()
        self.get_logger().info(f"goal ({goal[0]:.3f}, {goal[1]:.3f}, {goal[2]:.3f}) accepted: planning the walk to it")
        if walking:
            self._online_check()  # the update to the new goal: now, not at the next ONLINE_PERIOD

    # ---- worker -------------------------------------------------------------------------------
    def _run_worker(self) -> None:
        while True:
            with self._wake:
                while self._pending is None and self._online_job is None and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                online = self._online_job
                if online is None:
                    assert self._pending is not None
                    params, extra = self._pending
                    self._pending = None
                goal = self._goal
                self._planning = True
                cmd_time = self._cmd_time
            if online is not None:
                self._run_online(online, cmd_time)
                continue
            feet = None
            try:
                if goal is None:
                    plan = make_plan(params, self.robot, kinematics=self.kin, **self._options(extra))
                else:
                    from heeltoe_planner.plan import WHOLE_BODY_ITERATIONS
                    from heeltoe_planner.turning import plan_footsteps

                    opts = self._options(extra)  # the footstep planner has its own ZMP design
                    feet = self._rest_feet()  # after a walk: from where it ended, not the origin
                    plan = plan_footsteps(
                        self._goal_steps(goal, params, feet), params, self.robot, start=feet, kinematics=self.kin,
                        max_foot_pitch=opts["max_foot_pitch"], swing_height=opts["swing_height"],
                        whole_body_iterations=opts.get("whole_body_iterations", WHOLE_BODY_ITERATIONS),
                    )
                with self._lock:
                    seq = self._plans_published + 1
                msgs = plan_messages(plan, time.time_ns(), seq)
            except Exception as err:  # noqa: BLE001 - report, keep the old plan
                with self._lock:
                    self._last_error = str(err)
                    self._planning = False
                self.get_logger().error(f"replanning failed, the old plan stays published: {err}")
                self._publish_diagnostics()
                continue
            intent = self._Intent("goal", goal, params) if goal is not None else self._Intent("params", None, params)
            with self._lock:
                if self._stop:
                    return
                self._publish_plan(plan, msgs, seq, intent)
                self._goal_start_seq = seq if goal is not None and feet is not None else None
                self._last_error = ""
                self._planning = False
            self.get_logger().info(plan.summary_line())
            self._publish_diagnostics()

    def _publish_plan(self, plan: Plan, msgs: Any, seq: int, intent: Any) -> None:
        """Publish one plan's four messages (caller holds the lock) and remember it by ``seq``."""
        for pub, msg in zip((self.pub_traj, self.pub_zmp, self.pub_com, self.pub_markers), msgs):
            pub.publish(msg)
        self._plan = plan
        self._plans_published += 1
        self._published[seq] = (plan, intent)
        self._published_msgs[seq] = (plan, msgs)
        if plan.summary.get("splice_time_s") is None:
            self._awaiting = None  # a new walk: no update of the old one is pending
        for old in sorted(self._published)[:-PLANS_KEPT]:
            del self._published[old]
            self._published_msgs.pop(old, None)

    def _update_in_time(self, plan: Plan, recovery: bool = False) -> bool:
        """An update planned too slowly (its splice came within SPLICE_MARGIN of the walk while it
        was planned) is dropped and counted; the next timer period plans it again for the next
        step boundary (the controller would refuse it as late)."""
        from heeltoe_planner.online import RecedingHorizon

        now = self.get_clock().now().nanoseconds * 1e-9
        with self._lock:
            t0 = self._ctrl_walk_start
            from heeltoe_planner.online import SPLICE_MARGIN
            from heeltoe_planner.step_adjust import RECOVERY_MARGIN

            if t0 is None or RecedingHorizon.in_time(plan, now - t0, RECOVERY_MARGIN if recovery else SPLICE_MARGIN):
                return True
            if recovery:
                self._recovery_errors += 1
                self._last_recovery = f"recovery update for t = {float(plan.summary['splice_time_s']):.3f} s late"
                self._online_job = None
                self._planning = False
                return False
            self._updates_dropped_late += 1
            self._online_job = None
            self._planning = False
        self.get_logger().warning(
            f"plan update for t = {float(plan.summary['splice_time_s']):.3f} s dropped: the walk is at "
            f"t = {now - t0:.3f} s, nearer than the margin; planning it again for the next step")
        return False

    def _run_online(self, job: tuple[Any, ...], cmd_time: float | None) -> None:
        """Worker: plan an online job and publish it (an update names its splice time)."""
        try:
            tic = time.perf_counter()
            plan, intent = self._plan_online(job)
            planned = time.perf_counter()
            if plan is None:
                with self._lock:
                    if job[0] == "update":  # nothing to change: remember it was planned for this intent
                        seq = next((k for k, v in self._published.items() if v[0] is job[1]), None)
                        if seq is not None:
                            self._published[seq] = (job[1], job[3])
                    self._online_job = None
                    self._planning = False
                return
            if job[0] in ("update", "step") and not self._update_in_time(plan, job[0] == "step"):
                return
            with self._lock:
                seq = self._plans_published + 1
                # the plan it continues (an update, a recovery step): its messages' points are reused
                base = next((v for v in self._published_msgs.values() if v[0] is job[1]), None) \
                    if job[0] in ("update", "step") else None
            msgs = plan_messages(plan, time.time_ns(), seq, base)
            built = time.perf_counter()
        except Exception as err:  # noqa: BLE001 - report; the robot walks on with the plan it has
            if job[0] == "step":
                with self._lock:
                    self._recovery_errors += 1
                    self._last_recovery = f"recovery step refused: {err}"
                    self._online_job = None
                    self._planning = False
                self.get_logger().error(f"recovery step failed, the robot keeps its plan: {err}")
                return
            with self._lock:
                self._update_errors += 1
                self._last_update_error = str(err)
                self._online_job = None
                self._planning = False
                if job[0] == "update":  # do not retry the same infeasible intent every period
                    seq = next((k for k, v in self._published.items() if v[0] is job[1]), None)
                    if seq is not None:
                        self._published[seq] = (job[1], job[3])
            self.get_logger().error(f"online plan failed, the robot keeps its plan: {err}")
            if job[0] == "update" and job[3].kind == "params":
                with self._wake:  # a change the walk can't continue with (e.g. its timing): a new walk
                    self._pending = self._current({})
                    self._wake.notify_all()
            return
        with self._lock:
            self._publish_plan(plan, msgs, seq, intent)
            published = time.perf_counter()
            if job[0] == "step":
                self._recovery_updates += 1
                f = plan.summary["recovery_footstep"]
                self._last_recovery = f"plan {seq}: footstep {plan.summary['recovery_step']} at ({f[0]:.3f}, {f[1]:.3f})"
            if plan.summary.get("splice_time_s") is not None:
                self._updates_published += 1
                self._awaiting = (seq, float(plan.summary["splice_time_s"]))
            else:
                self._awaiting = None  # a new walk: no update of the old one is pending
            if cmd_time is not None:
                self._replan_ms.append(1e3 * (time.perf_counter() - cmd_time))
                self._replan_ms = self._replan_ms[-200:]
                if self._cmd_time == cmd_time:
                    self._cmd_time = None
            self._online_job = None
            self._planning = False
        splice = plan.summary.get("splice_time_s")
        if job[0] == "step":
            f = plan.summary["recovery_footstep"]
            self.get_logger().info(f"recovery step: plan {seq} moves footstep {plan.summary['recovery_step']} "
                                   f"({f[3]}) to ({f[0]:.4f}, {f[1]:.4f}) m, spliced at t = {float(splice or 0.0):.3f} s")
        what = "from rest" if splice is None else f"update at t = {float(splice):.3f} s"
        self.get_logger().info(
            f"plan {seq} ({what}, {intent.kind} {intent.value}): {plan.summary_line()}; planned in "
            f"{1e3 * (planned - tic):.1f} ms, messages {1e3 * (built - planned):.1f} ms, "
            f"published {1e3 * (published - built):.1f} ms"
            + ("" if cmd_time is None else f", {1e3 * (published - cmd_time):.1f} ms after the command"))
        self._publish_diagnostics()

    # ---- diagnostics --------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        with self._lock:
            plan, n, refused, refusal, error, busy = (
                self._plan, self._plans_published, self._refused, self._last_refusal, self._last_error, self._planning,
            )
            goal, goals, goals_refused, goal_refusal = (
                self._goal, self._goals_received, self._goals_refused, self._last_goal_refusal,
            )
        values: dict[str, object] = {"plans_published": n, "refused_changes": refused, dg.PLANNING: busy}
        with self._lock:
            rp = sorted(self._replan_ms)
            values.update({
                "mode": self._mode,
                "cmd_vel": "none" if self._cmd is None else ", ".join(f"{v:.3f}" for v in self._cmd),
                "cmd_vel_received": self._cmd_received,
                "cmd_vel_dropped": self._cmd_dropped,
                "cmd_vel_stale": self._cmd_stale,
                "last_cmd_vel_drop": self._last_cmd_drop,
                "updates_published": self._updates_published,
                "update_errors": self._update_errors,
                "updates_dropped_late": self._updates_dropped_late,
                "last_update_error": self._last_update_error,
                "step_requests": self._step_requests,
                "recovery_updates": self._recovery_updates,
                "recovery_errors": self._recovery_errors,
                "last_recovery": self._last_recovery,
                "controller_plan_seq": "n/a" if self._ctrl_seq is None else self._ctrl_seq,
                "replan_ms_p50": f"{rp[len(rp) // 2]:.1f}" if rp else "n/a",
                "replan_ms_p99": f"{rp[min(len(rp) - 1, int(0.99 * len(rp)))]:.1f}" if rp else "n/a",
            })
        if refusal:
            values["last_refusal"] = refusal
        values.update({"goals_received": goals, dg.GOALS_REFUSED: goals_refused})
        if goal_refusal:
            values[dg.LAST_GOAL_REFUSAL] = goal_refusal
        if goal is not None:
            values[dg.GOAL] = f"{goal[0]:.4f}, {goal[1]:.4f}, {goal[2]:.4f}"
        if plan is None:
            level, message = (DIAG_ERROR, f"no plan: {error}") if error else (DIAG_WARN, "planning")
        else:
            s = plan.summary
            values.update(
                {
                    "heel_toe": plan.params.heel_toe,
                    "trunk_model": s.get("trunk_model", ""),
                    dg.DURATION_S: f"{s['duration_s']:.3f}",
                    "samples": s["samples"],
                    "min_zmp_margin_mm": f"{1e3 * s['min_zmp_margin_m']:.2f}",
                    "three_mass_zmp_error_max_mm": f"{1e3 * s['three_mass_zmp_error_max_m']:.3g}",
                    "max_transition_residual_m": f"{s['max_transition_residual_m']:.2e}",
                    "planning_time_ms": f"{s['planning_time_ms']:.1f}",
                }
            )
            if "whole_body_zmp_error_rms_m" in s:
                values["whole_body_zmp_error_rms_mm"] = f"{1e3 * s['whole_body_zmp_error_rms_m']:.1f}"
                values["whole_body_zmp_error_max_mm"] = f"{1e3 * s['whole_body_zmp_error_max_m']:.1f}"
            if plan.transition is not None:
                values["theta_i_rad"] = f"{plan.transition.theta_i:.4f}"
                values["theta_e_rad"] = f"{plan.transition.theta_e:.4f}"
            level, message = (DIAG_WARN, f"replanning failed: {error}") if error else (DIAG_OK, "plan published")
        try:
            self.pub_diag.publish(make_diagnostics(self, level, message, values))
        except Exception:  # noqa: BLE001 - shutting down
            pass

    def close(self) -> None:
        """Stop the worker thread (called by heeltoe_msgs_py.base_node before destroy_node)."""
        with self._wake:
            self._stop = True
            self._wake.notify_all()
        self._worker.join(timeout=5.0)


def parameter_names() -> tuple[str, ...]:
    """Every parameter name the planner node has (its declarations, rclpy's and heeltoe's)."""
    return declared_names(PlannerNode._declare_parameters)


def main() -> None:
    main_wrapper(PlannerNode)


if __name__ == "__main__":
    main()
