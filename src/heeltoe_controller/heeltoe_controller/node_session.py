"""What the controller node decides between its messages and :class:`PreviewController`, ROS-free.

:class:`NodeSession` holds the core controller and the node's ROS-free parts -- the observation
gate (sets by stamp, episodes, lockstep re-sends: :mod:`heeltoe_controller.stamp_sets`), the
start gate, the plan intake and switch (plans prepared on a worker thread), the step watch and
the diagnostics counters -- and runs the node's protocol on them:

* a sensor message: :meth:`NodeSession.admit` (a re-send is answered from the cache, an old
  episode's message dropped, stamps going back start a new episode: the controller back to
  IDLE), then :meth:`NodeSession.keep` (is the tick due, or in FAULT held);
* a due tick: :meth:`NodeSession.tick` (the set taken, missed ticks counted, a FAULT ended by a
  complete set, a requested or automatic start, the controller's update, timed), then
  :meth:`NodeSession.step_request` after the command is out;
* the timer: :meth:`NodeSession.check_freshness` (stale sensors -> FAULT) and
  :meth:`NodeSession.due`; between ticks :meth:`NodeSession.sync` (the prepared plan or gains
  swapped in);
* parameters: :meth:`NodeSession.parameters_changed`; the start service: :meth:`NodeSession.start_request`;
  ``/diagnostics``: :meth:`NodeSession.diagnostics`.

The node (:mod:`heeltoe_controller.node`) converts messages, publishes and owns the timers.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

from heeltoe_controller import node_parameters as params
from heeltoe_controller.controller import PreviewController
from heeltoe_controller.controller_config import ControllerConfig
from heeltoe_controller.controller_output import ControllerOutput
from heeltoe_controller.node_diagnostics import NodeCounters, diagnostic_level, diagnostic_values
from heeltoe_controller.observation_intake import check_freshness, observation_from, stale_topics
from heeltoe_controller.plan_intake import PlanIntake, PlanReaders
from heeltoe_controller.plan_switch import Log, PlanSwitch
from heeltoe_controller.stamp_sets import Admission, Admit, Next, ObservationGate
from heeltoe_controller.start_gate import StartGate
from heeltoe_controller.step_adjust import StepMonitor, StepRequest
from heeltoe_controller.step_request import StepWatch
from heeltoe_model.robot import RobotParams
from heeltoe_msgs_py.types import Observation


@dataclass(frozen=True)
class Tick:
    """One computed tick: its stamp message (copied into the answer), time [s], observation and output."""

    stamp: Any
    t: float
    obs: Observation
    out: ControllerOutput


class NodeSession:
    """See the module docstring.  ``sensors``: the sensor topics in :func:`observation_from`'s
    order (joint states, left and right wrench, IMU, odometry), the first closing a tick's set;
    ``plans``: the plan topics (joint trajectory first); ``get(name)``: a parameter's value
    (``config``: :func:`heeltoe_controller.node_parameters.config_from` of them); ``read``: the plan
    messages' readers."""

    def __init__(self, robot: RobotParams, config: ControllerConfig, get: Callable[[str], Any],
                 sensors: tuple[str, ...], plans: tuple[str, ...], log: Log, read: PlanReaders) -> None:
        self.config = config
        self.robot = robot
        self.sensors, self.plan_topics, self.log = sensors, plans, log
        self.ctrl = PreviewController(robot, None, self.config)
        self.start = StartGate(bool(get("autostart")), float(get("start_delay")))
        self.gate = ObservationGate(len(sensors), sensors[0], self.config.dt)
        self.counters = NodeCounters(topics=sensors + plans)  # for /diagnostics
        self.plans = PlanIntake(plans, plans[0])
        self.worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="controller-prepare")
        self.switch = PlanSwitch(self.worker.submit, self.counters, log, read)
        self.step_watch = StepWatch(StepMonitor(robot, params.step_config(get, {})))
        self.period = self.config.dt  # the tick timer's period [s]
        self.last_state = self.ctrl.state

    def close(self) -> None:
        self.worker.shutdown(wait=False, cancel_futures=True)

    # ---- parameters and plans ------------------------------------------------------------------
    def refusal(self, changes: Iterable[tuple[str, Any]], get: Callable[[str], Any]) -> str | None:
        """On-set: why the parameter change is refused (:func:`heeltoe_controller.node_parameters.refusal`), or None."""
        return params.refusal(list(changes), get, self.config, self.plans.latest_trunk_model)

    def parameters_changed(self, names: set[str], get: Callable[[str], Any]) -> list[str]:
        """Post-set: take the new values of ``names``; the tuned ones (sorted; new gains are then
        prepared on the worker, see :meth:`sync`)."""
        if "autostart" in names:
            self.start.autostart = bool(get("autostart"))
        if "start_delay" in names:
            self.start.start_delay = float(get("start_delay"))
        if names & set(params.STEP_PARAMETERS):
            self.step_watch.monitor.config = params.step_config(get, {})
        tuned = names & (set(params.TUNABLE) | set(params.CONFIG_STEP_PARAMETERS))
        if tuned:
            self.config = params.config_from(get, {})
            self.switch.config_changed(self.config)
        return sorted(tuned)

    def sync(self) -> tuple[bool, ControllerConfig | None]:
        """Bring the controller to (target config, target plan), computed off the tick: (a plan
        update was spliced in or refused, the config now running if it changed)."""
        offered = self.switch.offer_pending(self.ctrl)
        return offered, self.switch.bring(self.ctrl, self.config)

    def offer_plan(self, topic: str, msg: Any) -> None:
        """A plan message; a complete plan is built on the worker (its done callback runs there too)."""
        msgs = self.plans.offer(topic, msg)
        if msgs is not None:
            fut = self.worker.submit(self.switch.build, self.robot, self.ctrl, lambda: self.config, msgs,
                                     self.plan_topics)
            fut.add_done_callback(lambda f: self.switch.built(f, self.ctrl))

    # ---- sensors -------------------------------------------------------------------------------
    def admit(self, topic: str, ns: int, tag: str | None) -> Admission:
        """A sensor message of ``topic`` stamped ``ns`` (``tag``: its episode); a new episode
        (stamps went back: a sim reset) is started here -- the old stamps forgotten, back to IDLE."""
        adm = self.gate.admit(topic, ns, tag, self.period)
        if adm.kind is Admit.NEW_EPISODE:
            self.counters.time_resets += 1
            self.log.warning(
                f"observation time went back to {ns * 1e-9:.3f} s (last answered "
                f"{(adm.last_answered_ns or 0) * 1e-9:.3f} s): new episode, controller reset to IDLE"
            )
            self.gate.new_episode(ns)
            self.start.new_episode(ns * 1e-9)
            self.ctrl.reset()
            self.step_watch.monitor.reset()
        return adm

    def keep(self, topic: str, ns: int, stamp: Any, sample: Any, adm: Admission) -> Next:
        """Store an admitted message: the tick is due (TICK), held in FAULT (HOLD) or waits."""
        return self.gate.keep(topic, ns, stamp, sample, adm.fresh, self.period, self.ctrl.state == "FAULT")

    def stale(self, now: float) -> list[tuple[str, float]]:
        return stale_topics(self.gate.sets.last_stamp, self.sensors, now, self.config.sensor_timeout)

    def check_freshness(self, now: float) -> str:
        """At the timer: :func:`check_freshness` ("stale": no tick now)."""
        return check_freshness(self.ctrl, self.counters, self.stale(now), self.config.sensor_timeout, now)

    def due(self) -> int | None:
        """At the timer: the stamp of the newest complete new set (None: answered when it completes)."""
        return self.gate.due(self.period)

    # ---- ticks ---------------------------------------------------------------------------------
    def tick(self, ns: int) -> Tick:
        """Compute the tick stamped ``ns`` [ns] (call :meth:`sync` first)."""
        entry, stamp, missed = self.gate.take(ns, self.period)
        t = ns * 1e-9
        self.counters.missed += missed
        check_freshness(self.ctrl, self.counters, [], self.config.sensor_timeout, t)  # a complete set ends a FAULT
        started = self.start.at_tick(t, self.ctrl, self.switch.target, self.step_watch.monitor)
        if started is not None:
            (self.log.info if started[0] else self.log.warning)(started[1])
        obs = observation_from(entry, t, *self.sensors)
        tic = time.perf_counter()
        out = self.ctrl.update(obs, t)
        self.counters.tick_us.append((time.perf_counter() - tic) * 1e6)
        self.counters.ticks += 1
        return Tick(stamp, t, obs, out)

    def step_request(self, tick: Tick) -> StepRequest | None:
        """After the tick's command is out: the ZMP error kept, a step adjustment asked for if due."""
        self.counters.last_error = tick.out.zmp_error
        return self.step_watch.update(self.ctrl, tick.obs.base_linear_velocity, tick.out, tick.t)

    def state_changed(self) -> tuple[str, str] | None:
        """(old, new) when the controller's state changed since the last call, else None."""
        if self.ctrl.state == self.last_state:
            return None
        old, self.last_state = self.last_state, self.ctrl.state
        return old, self.ctrl.state

    # ---- service and diagnostics ---------------------------------------------------------------
    def start_request(self, now: float) -> tuple[bool, str]:
        """The start service at ``now`` [s]; a success is taken by the next tick (plan time 0 = its stamp)."""
        fresh = bool(self.gate.sets.last_stamp) and not self.stale(now)
        return self.start.request(self.ctrl.reference is not None, fresh, self.counters.fault_reason,
                                  self.ctrl.state, now)

    def diagnostics(self) -> tuple[str, str, dict[str, object]]:
        """(level "ok" | "warn" | "error", message, values) of the node's status."""
        sw = self.switch
        values = diagnostic_values(self.ctrl, self.counters, sw.splice, self.step_watch.monitor, self.gate.lockstep,
                                   sw.target)
        level, msg = diagnostic_level(values, bool(self.gate.sets.last_stamp), self.ctrl.reference is not None)
        return level, msg, values

