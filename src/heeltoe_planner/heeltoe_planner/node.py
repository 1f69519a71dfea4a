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
OnlineSession`'s, the planning :mod:`heeltoe_planner.planner_jobs`', the worker thread
:mod:`heeltoe_planner.plan_worker`'s, the parameters (validated in the on-set callback by a ~20 ms
analytic-IK plan) :mod:`heeltoe_planner.planner_parameters`'.  Threads: the executor runs the
callbacks and timers (the online check every ``ONLINE_PERIOD`` of the node clock); the worker
plans and publishes the plans under the lock; both publish diagnostics.
"""

from __future__ import annotations

import threading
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

from heeltoe_model.robot import default_robot_config_path, load_robot
from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_msgs_py import base_node as bn
from heeltoe_msgs_py import contract as ct
from heeltoe_planner.online import RecedingHorizon
from heeltoe_planner.online_session import OnlineSession
from heeltoe_planner.plan_topics import plan_payloads
from heeltoe_planner.plan_worker import PlanOutlet, PlanWorker
from heeltoe_planner.planner_jobs import check_change, checked_goal
from heeltoe_planner.planner_parameters import (
    ONLINE_FIELDS,
    PLAN_FIELDS,
    parameter_specs,
    refusal_reason,
    walk_config,
)

ONLINE_PERIOD = 0.05  # [s] node clock: how often the online walk checks whether to plan (issue #14)
LEVELS = {"ok": bn.DIAG_OK, "warn": bn.DIAG_WARN, "error": bn.DIAG_ERROR}


class PlannerNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__(ct.NODE_PLANNER)
        if "use_sim_time" not in getattr(self, "_parameter_overrides", {}):  # contract: sim time by default
            self.set_parameters([Parameter("use_sim_time", value=True)])
        self._declare_parameters()
        bn.check_parameter_overrides(self)  # an undeclared name: the node exits 2 before it plans
        self.robot = load_robot(self.get_parameter("robot_config").value or None)
        from heeltoe_model.inverse_kinematics import make_ik
        from heeltoe_model.kinematics import RobotKinematics

        self.kin = RobotKinematics(self.robot)
        self.analytic_ik = make_ik("analytic", self.robot)
        self.pub_traj, self.pub_zmp, self.pub_com, self.pub_markers, self.pub_diag = (
            self.create_publisher(kind, topic.name, bn.qos_profile(topic)) for kind, topic in (
                (JointTrajectory, ct.TOPIC_PLAN_JOINT_TRAJECTORY), (Path, ct.TOPIC_PLAN_ZMP), (Path, ct.TOPIC_PLAN_COM),
                (MarkerArray, ct.TOPIC_PLAN_FOOTSTEPS), (DiagnosticArray, ct.TOPIC_DIAGNOSTICS)))

        lock = threading.Lock()
        params, extra = self._current({})  # raises (node exits with the reason) if the start values are bad
        rh = RecedingHorizon(self.robot, horizon_steps=int(self.get_parameter("horizon_steps").value),
                             lead_time=float(self.get_parameter("replan_lead_time").value), kinematics=self.kin)
        self.s = OnlineSession(lock, threading.Condition(lock), rh,
                               (params, extra) if self.get_parameter("initial_plan").value else None)
        self._start_client = self.create_client(Trigger, ct.SERVICE_START)
        log = self.get_logger()
        self._worker = PlanWorker(self.s, self.robot, self.kin, PlanOutlet(
            plan_payloads, self._publish, log.info, log.warning, log.error, self._publish_diagnostics, self._now,
            lambda: self._current({})))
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
        bn.declare_specs(self, parameter_specs(str(default_robot_config_path())))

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
        now = self._now()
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
        params, extra = self._current({})
        self.s.check(self._now(), params, extra, float(self.get_parameter("cmd_vel_timeout").value),
                     self._start_client.service_is_ready, self._ask_start)

    def _ask_start(self, line: str) -> None:
        self._start_client.call_async(Trigger.Request())
        self.get_logger().info(line)

    # ---- the worker's outlet (heeltoe_planner.plan_worker) -----------------------------------------
    def _publish(self, msgs: Any) -> None:
        for pub, msg in zip((self.pub_traj, self.pub_zmp, self.pub_com, self.pub_markers), msgs):
            pub.publish(msg)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _publish_diagnostics(self) -> None:
        level, message, values = self.s.diagnostics()
        try:
            self.pub_diag.publish(bn.make_diagnostics(self, LEVELS[level], message, values))
        except Exception:  # noqa: BLE001 - shutting down
            pass

    def close(self) -> None:
        """Stop the worker thread (called by heeltoe_msgs_py.base_node before destroy_node)."""
        self._worker.close(timeout=5.0)


_ENTRY = bn.NodeEntry(PlannerNode)
parameter_names = _ENTRY.parameter_names  # every parameter name of the node (walk.py checks overrides against them)
parameter_defaults = _ENTRY.parameter_defaults  # each declared parameter's default (the README's table)
main = _ENTRY.main  # the console script


if __name__ == "__main__":
    main()
