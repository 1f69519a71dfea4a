"""ROS 2 node ``heeltoe_planner``: publishes the walk plan of :func:`heeltoe_planner.plan.make_plan`.

Out (latched, contract QoS), all four from the same plan (:mod:`heeltoe_planner.plan_topics`):
``/heeltoe_planner/joint_trajectory`` (12 joints, positions + velocities, time_from_start = plan
time; frame_id: sequence number, splice time, trunk model, :mod:`heeltoe_msgs_py.plan_id`),
``/heeltoe_planner/zmp_reference`` and ``/heeltoe_planner/com_reference`` (nav_msgs/Path in
``odom``, poses stamped with their sample time), ``/heeltoe_planner/footsteps`` (MarkerArray);
``/diagnostics`` at 1 Hz (steady clock) and on every change; start requests.  In: ``/goal_pose``,
``/cmd_vel`` (TwistStamped; ``cmd_vel_stamped:=false``: Twist), ``/diagnostics``, step requests.

The ROS wiring only (issue #12): the walking state and every decision (which walk or online job
to plan, validation, counters, /diagnostics values) are :class:`heeltoe_planner.online_session.
OnlineSession`'s, the planning :mod:`heeltoe_planner.planner_jobs`', the parameters (validated in
the on-set callback by a ~20 ms analytic-IK plan) :mod:`heeltoe_planner.planner_parameters`'.
Threads: the executor runs the callbacks and timers (the online check every ``ONLINE_PERIOD`` of
the node clock); the worker plans and publishes the plans under the lock; both publish diagnostics.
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

from heeltoe_msgs_py import base_node as bn
from heeltoe_msgs_py import contract as ct
from heeltoe_msgs_py.parameter_names import declared_names
from heeltoe_msgs_py.robot import default_robot_config_path, load_robot
from heeltoe_planner.online import Intent, RecedingHorizon
from heeltoe_planner.online_session import OnlineSession
from heeltoe_planner.params import PlanningError, WalkParams
from heeltoe_planner.plan import Plan
from heeltoe_planner.plan_topics import plan_payloads
from heeltoe_planner.planner_jobs import check_change, checked_goal, online_line, online_plan, recovery_line, walk_plan
from heeltoe_planner.planner_parameters import (
    ONLINE_FIELDS,
    PLAN_FIELDS,
    ParameterSpec,
    parameter_specs,
    refusal_reason,
    walk_config,
)

ONLINE_PERIOD = 0.05  # [s] node clock: how often the online walk checks whether to plan (issue #14)
LEVELS = {"ok": bn.DIAG_OK, "warn": bn.DIAG_WARN, "error": bn.DIAG_ERROR}


def _descriptor(p: ParameterSpec) -> Any:
    if isinstance(p.default, bool):
        return bn.bool_descriptor(p.description, read_only=p.read_only)
    if isinstance(p.default, str):
        return bn.string_descriptor(p.description, read_only=p.read_only, choices=p.choices)
    if isinstance(p.default, int):
        return bn.int_descriptor(p.description, int(p.lo), int(p.hi), read_only=p.read_only)
    return bn.float_descriptor(p.description, p.lo, p.hi, read_only=p.read_only)


class PlannerNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__(ct.NODE_PLANNER)
        if "use_sim_time" not in getattr(self, "_parameter_overrides", {}):  # contract: sim time by default
            self.set_parameters([Parameter("use_sim_time", value=True)])
        self._declare_parameters()
        bn.check_parameter_overrides(self)  # an undeclared name: the node exits 2 before it plans
        self.robot = load_robot(self.get_parameter("robot_config").value or None)
        from heeltoe_planner.inverse_kinematics import make_ik
        from heeltoe_planner.kinematics import RobotKinematics

        self.kin = RobotKinematics(self.robot)
        self.analytic_ik = make_ik("analytic", self.robot)
        self.pub_traj, self.pub_zmp, self.pub_com, self.pub_markers, self.pub_diag = (
            self.create_publisher(kind, topic.name, bn.qos_profile(topic)) for kind, topic in (
                (JointTrajectory, ct.TOPIC_PLAN_JOINT_TRAJECTORY), (Path, ct.TOPIC_PLAN_ZMP), (Path, ct.TOPIC_PLAN_COM),
                (MarkerArray, ct.TOPIC_PLAN_FOOTSTEPS), (DiagnosticArray, ct.TOPIC_DIAGNOSTICS)))

        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._stop = False
        params, extra = self._current({})  # raises (node exits with the reason) if the start values are bad
        rh = RecedingHorizon(self.robot, horizon_steps=int(self.get_parameter("horizon_steps").value),
                             lead_time=float(self.get_parameter("replan_lead_time").value), kinematics=self.kin)
        self.s = OnlineSession(self._lock, self._wake, rh,
                               (params, extra) if self.get_parameter("initial_plan").value else None)
        self._start_client = self.create_client(Trigger, ct.SERVICE_START)
        self._worker = threading.Thread(target=self._run_worker, name="heeltoe-planner-worker", daemon=True)
        self._worker.start()
        cmd_type = TwistStamped if self.get_parameter("cmd_vel_stamped").value else Twist
        for kind, topic, callback in ((PoseStamped, ct.TOPIC_GOAL_POSE, self._on_goal),
                                      (cmd_type, ct.TOPIC_CMD_VEL, self._on_cmd_vel),
                                      (PointStamped, ct.TOPIC_STEP_REQUEST, self._on_step_request),
                                      (DiagnosticArray, ct.TOPIC_DIAGNOSTICS, self._on_diagnostics)):
            self.create_subscription(kind, topic.name, callback, bn.qos_profile(topic))
        self.create_timer(ONLINE_PERIOD, self._online_check)  # node clock (sim time)
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._accepted)
        bn.enforce_parameter_types(self)
        self.create_timer(1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"planning {params} with robot {self.robot.source}")

    def _declare_parameters(self) -> None:
        """Declare every planner parameter (also run by :func:`parameter_names`, on a recorder)."""
        for p in parameter_specs(str(default_robot_config_path())):
            self.declare_parameter(p.name, p.default, _descriptor(p))

    # ---- parameters ---------------------------------------------------------------------------
    def _current(self, changes: dict[str, Any]) -> tuple[WalkParams, dict[str, Any]]:
        return walk_config(lambda n: self.get_parameter(n).value, changes)

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters if p.name in PLAN_FIELDS}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            params, extra = self._current(changes)
            check_change(params, extra, self.robot, self.kin, self.analytic_ik)
        except PlanningError as err:
            self.s.refuse_change(reason := refusal_reason(changes, err))
            self.get_logger().warning(f"refused {changes}: {err}")
            return SetParametersResult(successful=False, reason=reason)
        except Exception as err:  # noqa: BLE001 - never let a planner bug take the node down
            return SetParametersResult(successful=False, reason=f"planner error: {err!r}")
        return SetParametersResult(successful=True)

    def _accepted(self, parameters: list[Parameter]) -> None:
        if {p.name for p in parameters} & set(ONLINE_FIELDS):
            self.s.set_horizon(int(self.get_parameter("horizon_steps").value),
                               float(self.get_parameter("replan_lead_time").value))
        if not any(p.name in PLAN_FIELDS for p in parameters):
            return
        if self.s.walking():  # from the next planned step: an update (_online_check); a full plan if it can't
            self.get_logger().info("parameter change while walking: it takes effect from the next planned step")
            return
        self.s.request_walk(self._current({}))

    # ---- subscriptions and the online timer ---------------------------------------------------
    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith(ct.NODE_CONTROLLER):
                self.s.on_controller({kv.key: kv.value for kv in st.values})

    def _on_step_request(self, msg: PointStamped) -> None:
        """/heeltoe_controller/step_request: kept (the newest one) for the online timer."""
        d = (float(msg.point.x), float(msg.point.y))
        if self.s.on_step_request(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, d, msg.header.frame_id):
            self.get_logger().info(f"step request: move the next footstep by ({d[0]:+.3f}, {d[1]:+.3f}) m")

    def _on_cmd_vel(self, msg: Any) -> None:
        """/cmd_vel: validated (NaN, huge: dropped and counted; stale on arrival: counted, taken as zero)."""
        now = self.get_clock().now().nanoseconds * 1e-9
        twist, h = (msg.twist, msg.header) if hasattr(msg, "header") else (msg, None)
        stamp = h.stamp.sec + 1e-9 * h.stamp.nanosec if h is not None and (h.stamp.sec or h.stamp.nanosec) else now
        raw = (twist.linear.x, twist.linear.y, twist.angular.z)
        changed, dropped = self.s.on_cmd_vel(raw, now, stamp, float(self.get_parameter("cmd_vel_timeout").value))
        if dropped is not None:
            self.get_logger().warning(f"/cmd_vel dropped: {dropped}", throttle_duration_sec=1.0)
        elif changed:  # plan for it now, not at the next ONLINE_PERIOD (the timer goes on as before)
            self._online_check()

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            p, q = msg.pose.position, msg.pose.orientation
            params, extra = self._current({})
            goal = checked_goal(msg.header.frame_id, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w), params, self.robot,
                                self.s.rest_feet())
        except Exception as err:  # noqa: BLE001 - PlanningError, or a planner bug: never take the node down
            reason = str(err) if isinstance(err, PlanningError) else f"planner error: {err!r}"
            self.s.refuse_goal(reason)
            self.get_logger().warning(f"goal refused: {reason}")
            self._publish_diagnostics()
            return
        walking = self.s.walking()
        self.s.accept_goal(goal, (params, extra), walking)
        self.get_logger().info(f"goal ({goal[0]:.3f}, {goal[1]:.3f}, {goal[2]:.3f}) accepted: planning the walk to it")
        if walking:
            self._online_check()  # the update to the new goal: now, not at the next ONLINE_PERIOD

    def _online_check(self) -> None:
        """Timer (node clock): :meth:`OnlineSession.check`; the planning runs on the worker thread."""
        now = self.get_clock().now().nanoseconds * 1e-9
        params, extra = self._current({})
        self.s.check(now, params, extra, float(self.get_parameter("cmd_vel_timeout").value),
                     self._start_client.service_is_ready, self._ask_start)

    def _ask_start(self, line: str) -> None:
        self._start_client.call_async(Trigger.Request())
        self.get_logger().info(line)

    # ---- worker -------------------------------------------------------------------------------
    def _run_worker(self) -> None:
        while True:
            with self._wake:
                while not self.s.has_work() and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                online, walk, goal, cmd_time = self.s.take_work()
            if online is not None:
                self._run_online(online, cmd_time)
                continue
            assert walk is not None
            params, extra = walk
            try:
                feet = None if goal is None else self.s.rest_feet()  # after a walk: from where it ended
                plan = walk_plan(goal, params, extra, self.robot, self.kin, feet)
                seq = self.s.next_seq()
                msgs = plan_payloads(plan, time.time_ns(), seq)
            except Exception as err:  # noqa: BLE001 - report, keep the old plan
                self.s.walk_failed(err)
                self.get_logger().error(f"replanning failed, the old plan stays published: {err}")
                self._publish_diagnostics()
                continue
            intent = Intent("goal", goal, params) if goal is not None else Intent("params", None, params)
            with self._lock:
                if self._stop:
                    return
                self._publish_plan(plan, msgs, seq, intent)
                self.s.walk_published(seq if goal is not None and feet is not None else None)
            self.get_logger().info(plan.summary_line())
            self._publish_diagnostics()

    def _publish_plan(self, plan: Plan, msgs: Any, seq: int, intent: Any) -> None:
        """Publish one plan's four serialized messages (caller holds the lock), remember it by ``seq``."""
        for pub, msg in zip((self.pub_traj, self.pub_zmp, self.pub_com, self.pub_markers), msgs):
            pub.publish(msg)
        self.s.record(plan, seq, intent)

    def _run_online(self, job: tuple[Any, ...], cmd_time: float | None) -> None:
        """Worker: plan an online job and publish it (an update names its splice time)."""
        try:
            tic = time.perf_counter()
            plan, intent = online_plan(job, self.s.rh, self.robot, self.kin)
            planned = time.perf_counter()
            if plan is None:
                self.s.online_unchanged(job)
                return
            late = self.s.late_update(job, plan, self.get_clock().now().nanoseconds * 1e-9)  # None: in time
            if late is not None:  # dropped (with the warning, if any)
                if late:
                    self.get_logger().warning(late)
                return
            seq = self.s.next_seq()
            msgs = plan_payloads(plan, time.time_ns(), seq)
            built = time.perf_counter()
        except Exception as err:  # noqa: BLE001 - report; the robot walks on with the plan it has
            retry = self.s.online_failed(job, err)
            what = "recovery step" if job[0] == "step" else "online plan"
            self.get_logger().error(f"{what} failed, the robot keeps its plan: {err}")
            if retry:
                with self._wake:  # a change the walk can't continue with (e.g. its timing): a new walk
                    self.s.pending = self._current({})
                    self._wake.notify_all()
            return
        with self._lock:
            self._publish_plan(plan, msgs, seq, intent)
            published = time.perf_counter()
            self.s.online_published(plan, seq, job, cmd_time)
        if job[0] == "step":
            self.get_logger().info(recovery_line(plan, seq))
        self.get_logger().info(online_line(plan, seq, intent, tic, planned, built, published, cmd_time))
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        level, message, values = self.s.diagnostics()
        try:
            self.pub_diag.publish(bn.make_diagnostics(self, LEVELS[level], message, values))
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
    bn.main_wrapper(PlannerNode)


if __name__ == "__main__":
    main()
