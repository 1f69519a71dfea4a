"""One in-process closed loop (issue #12): a controller core ticking against a backend, no ROS.

The lockstep nodes' tick protocol (observation at t_k -> command -> step to t_k+1) in one process,
for tools, benchmarks and tests: :func:`run_episode` runs a given controller against any
:class:`heeltoe_sim.backend_protocol.Backend` (PyBullet, MuJoCo, the ideal three-mass world);
:func:`in_process_walk` builds the table 7.1 walk on a physics backend around it (planner core ->
controller core with ``config/controller.yaml`` -> PyBullet by default), the loop of
``tools/closed_loop.py``.  A 12-step walk takes ~15 s here instead of ~90 s through the nodes.

The phases of one episode, per observation at ``t``:

1. settle: the controller holds (IDLE) until ``t + 1e-9 >= start_time``, then ``start(t)``;
2. pushes: every push due (``t + 1e-9 >= t_push``) is given to the backend;
3. ``tick_hook(ctrl, t)``, the controller's ``update(obs, t)``, ``post_hook(ctrl, obs, out, t)``;
4. stop: on FALLEN (``fell_at = t``), or ``settle_after_done`` [s] after the first DONE tick;
5. record (rows, trace, commands; ``record_hook(obs, out, update_s)`` once started), step;

until the observation time reaches ``end_time``.  The backend is closed at the end, also on error.

Figures (:func:`episode_figures`): ZMP tracking RMS per axis over the rows (WALKING ticks with a
defined measured ZMP; the node-run metrics' function, :func:`heeltoe_walk.metrics.zmp_metrics`),
its 95th percentile, the final trunk position error against a goal, the joint tracking error.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from heeltoe_controller.controller import PreviewController
from heeltoe_controller.controller_config import DONE, FALLEN, WALKING, ControllerConfig
from heeltoe_controller.controller_output import ControllerOutput
from heeltoe_msgs_py.types import Observation
from heeltoe_sim.backend_protocol import Backend
from heeltoe_walk.constants import NODES, SETTLE_S
from heeltoe_walk.metrics import SupportTicks, zmp_metrics

TickHook = Callable[[Any, float], None]  # (controller, t) before the tick
PostHook = Callable[[Any, Observation, ControllerOutput, float], None]  # (controller, obs, out, t) after it
RecordHook = Callable[[Observation, ControllerOutput, float], None]  # (obs, out, wall time of the update [s])
BackendFactory = Callable[..., Backend]  # (robot, physics_rate_hz, control_rate_hz, **kw) -> Backend
Push = tuple[float, float, float]  # (sim time [s], f_x, f_y [N]) in world axes, f_z = 0

PHYSICS_RATE_HZ = 1000.0  # [Hz] the physics backends' rate in :func:`in_process_walk` (the sim node's)
TAIL_S = 0.5  # [s] sim time :func:`in_process_walk` runs past the plan's end
# the in-process loop has no support polygon: only the tracking part of zmp_metrics is used
_NO_POLYGON = SupportTicks(t=np.zeros(0), zmp_xy=np.zeros((0, 2)), margin=np.zeros(0), bounds=np.zeros((0, 4)),
                           polygons=[])


@dataclass(frozen=True)
class EpisodeResult:
    """One episode.  ``rows`` (K, 6): t, plan tick, measured ZMP x, y, reference ZMP x, y [m] of
    the WALKING ticks with a defined measured ZMP; ``trace``: (plan tick, observation, output) of
    every WALKING tick; ``commands`` (K, 13): t and the commanded joint positions of the WALKING
    and DONE ticks; ``q_err`` (K, 12): |q - q_cmd| [rad] at the observation after each of those
    commands; ``last``: the final observation; ``figures``: :func:`episode_figures`."""

    rows: np.ndarray
    trace: list[tuple[int, Observation, ControllerOutput]]
    commands: np.ndarray
    q_err: np.ndarray
    fell_at: float | None
    last: Observation
    figures: dict[str, Any] = field(default_factory=dict)


def zmp_rms_mm(err: np.ndarray) -> np.ndarray:
    """(2,) RMS per axis [mm] of a (K, 2) ZMP error [m] (NaN for K = 0): the ZMP tracking RMS of
    the node-run metrics, :func:`heeltoe_walk.metrics.zmp_metrics` (without a support polygon)."""
    m = zmp_metrics(err, _NO_POLYGON)
    return np.array([m["zmp_rms_x_mm"], m["zmp_rms_y_mm"]])


def episode_figures(rows: np.ndarray, q_err: np.ndarray, fell_at: float | None,
                    final_xy_error: np.ndarray | None) -> dict[str, Any]:
    """The episode's figures (JSON-ready): ``fell_at`` [s] or None, ``zmp_rms_mm`` and
    ``zmp_p95_mm`` per axis (measured - reference over ``rows``), ``final_err_cm`` (|final trunk
    xy - goal|, None without a goal), ``q_err_rms_mrad`` / ``q_err_max_mrad``, ``ticks`` (rows)."""
    err = rows[:, 2:4] - rows[:, 4:6]
    qe = q_err if len(q_err) else np.zeros((1, 12))
    return {
        "fell_at": fell_at,
        "zmp_rms_mm": zmp_rms_mm(err).round(1).tolist(),
        "zmp_p95_mm": (1e3 * np.percentile(np.abs(err), 95, axis=0)).round(1).tolist() if len(rows) else None,
        "final_err_cm": None if final_xy_error is None else round(100 * float(np.linalg.norm(final_xy_error)), 2),
        "q_err_rms_mrad": round(1e3 * float(np.sqrt(np.mean(qe**2))), 2),
        "q_err_max_mrad": round(1e3 * float(qe.max()), 1),
        "ticks": len(rows),
    }


class _Episode:
    """The mutable state of one :func:`run_episode` (see the module docstring for the phases)."""

    def __init__(self, ctrl: Any, backend: Backend, start_time: float, pushes: Sequence[Push],
                 hooks: tuple[TickHook | None, PostHook | None, RecordHook | None],
                 settle_after_done: float | None) -> None:
        self.ctrl, self.backend, self.start_time = ctrl, backend, float(start_time)
        self.pushes = sorted(pushes)
        self.tick_hook, self.post_hook, self.record_hook = hooks
        self.settle_after_done = settle_after_done
        self.started = False
        self.t_done: float | None = None
        self.fell_at: float | None = None
        self.rows: list[tuple[float, ...]] = []
        self.trace: list[tuple[int, Observation, ControllerOutput]] = []
        self.cmds: list[np.ndarray] = []
        self.q_err: list[np.ndarray] = []

    def before(self, t: float) -> None:
        """Phases 1-2 and the tick hook: start the walk once due, give the due pushes."""
        if not self.started and t + 1e-9 >= self.start_time:
            self.ctrl.start(t)
            self.started = True
        while self.pushes and t + 1e-9 >= self.pushes[0][0]:
            _, fx, fy = self.pushes.pop(0)
            self.backend.push([fx, fy, 0.0])
        if self.tick_hook is not None:
            self.tick_hook(self.ctrl, t)

    def stops(self, out: ControllerOutput, t: float) -> bool:
        """Phase 4: True when the episode ends at this tick (before recording it)."""
        if self.ctrl.state == FALLEN:
            self.fell_at = t
            return True
        if self.started and out.state == DONE and self.t_done is None:
            self.t_done = t
        return self.settle_after_done is not None and self.t_done is not None and t > self.t_done + self.settle_after_done

    def record(self, obs: Observation, out: ControllerOutput, t: float, update_s: float) -> None:
        """Phase 5's records of the tick at ``t``."""
        if out.state == WALKING and out.zmp_measured is not None:
            self.rows.append((t, out.tick, *out.zmp_measured, *out.zmp_reference))
        if out.state == WALKING:
            self.trace.append((out.tick, obs, out))
        if out.state in (WALKING, DONE):
            self.cmds.append(np.concatenate([[t], out.command.position]))
        if self.started and self.record_hook is not None:
            self.record_hook(obs, out, update_s)

    def step(self, out: ControllerOutput) -> Observation:
        """Phase 5's step, and the joint tracking error of its command."""
        obs_next = self.backend.step(out.command)
        if self.ctrl.state in (WALKING, DONE):
            self.q_err.append(np.abs(obs_next.q - out.command.position))
        return obs_next


def run_episode(controller: Any, backend: Backend, *, start_time: float = 0.0, end_time: float = math.inf,
                pushes: Sequence[Push] = (), tick_hook: TickHook | None = None, post_hook: PostHook | None = None,
                record_hook: RecordHook | None = None, settle_after_done: float | None = None,
                goal_xy: np.ndarray | None = None) -> EpisodeResult:
    """Reset ``backend`` and tick ``controller`` (a :class:`PreviewController`) against it until
    the observation time reaches ``end_time`` [s] (or a stop, module docstring); ``goal_xy``: the
    trunk position [m] the final error is measured against (the plan's last)."""
    ep = _Episode(controller, backend, start_time, pushes, (tick_hook, post_hook, record_hook), settle_after_done)
    clock = time.perf_counter
    try:
        obs = backend.reset()
        while obs.t < end_time:
            t = obs.t
            ep.before(t)
            tic = clock()
            out = controller.update(obs, t)
            update_s = clock() - tic
            if ep.post_hook is not None:
                ep.post_hook(controller, obs, out, t)
            if ep.stops(out, t):
                break
            ep.record(obs, out, t, update_s)
            obs = ep.step(out)
    finally:
        backend.close()
    rows = np.array(ep.rows) if ep.rows else np.zeros((0, 6))
    q_err = np.array(ep.q_err) if ep.q_err else np.zeros((0, 12))
    final = None if goal_xy is None else np.asarray(obs.base_position)[:2] - np.asarray(goal_xy)[:2]
    return EpisodeResult(
        rows=rows, trace=ep.trace, commands=np.array(ep.cmds) if ep.cmds else np.zeros((0, 13)), q_err=q_err,
        fell_at=ep.fell_at, last=obs, figures=episode_figures(rows, q_err, ep.fell_at, final),
    )


# ---------------------------------------------------------------------------------------------
# the table 7.1 walk on a physics backend (tools/closed_loop.py, bench, tests)
# ---------------------------------------------------------------------------------------------
def yaml_controller_config() -> ControllerConfig:
    """ControllerConfig with config/controller.yaml's values (as walk.py runs the node)."""
    from heeltoe_controller.node_parameters import NODE_APPROACH_TIME
    from heeltoe_walk.parameters import load_yaml_params

    _, node_name, path = NODES["controller"]
    params = load_yaml_params(path, node_name)
    fields = set(ControllerConfig.__dataclass_fields__)
    kw: dict[str, Any] = {"approach_time": NODE_APPROACH_TIME}
    kw.update({k: v for k, v in params.items() if k in fields})
    for k, v in kw.items():
        if isinstance(v, int) and not isinstance(v, bool) and isinstance(getattr(ControllerConfig, k, 0.0), float):
            kw[k] = float(v)
    return ControllerConfig(**kw)


def table_plan(plan_kw: dict[str, Any] | None = None) -> Any:
    """The planner's plan of ``WalkParams`` with ``plan_kw``'s fields changed (default: table 7.1)."""
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.plan import make_plan

    return make_plan(replace(WalkParams(), **(plan_kw or {})), load_robot())


def pybullet_backend(robot: Any, physics_rate_hz: float, control_rate_hz: float, **kw: Any) -> Backend:
    """The default :data:`BackendFactory`: :class:`heeltoe_sim.backend.PyBulletBackend`."""
    from heeltoe_sim.backend import PyBulletBackend

    return PyBulletBackend(robot, physics_rate_hz, control_rate_hz, **kw)


def in_process_walk(plan: Any, ctrl_kw: dict[str, Any] | None = None, *, sim_kw: dict[str, Any] | None = None,
                    pushes: Sequence[Push] = (), tick_hook: TickHook | None = None, post_hook: PostHook | None = None,
                    tail: float = TAIL_S, backend_factory: BackendFactory | None = None) -> EpisodeResult:
    """Walk ``plan`` (a planner plan, e.g. :func:`table_plan` or a footstep plan of
    heeltoe_planner.turning) with the controller core on ``config/controller.yaml`` plus
    ``ctrl_kw``, on ``backend_factory(robot, PHYSICS_RATE_HZ, rate_hz, stand_height=..., **sim_kw)``
    (default PyBullet): settle ``SETTLE_S`` (walk.py's), walk, ``tail`` [s] more."""
    from heeltoe_controller.reference import ReferenceTrajectory
    from heeltoe_model.robot import load_robot

    robot = load_robot()
    ref = ReferenceTrajectory.from_plan(plan, robot)
    cfg = replace(yaml_controller_config(), **(ctrl_kw or {}))
    ctrl = PreviewController(robot, ref, cfg)
    factory = pybullet_backend if backend_factory is None else backend_factory
    backend = factory(robot, PHYSICS_RATE_HZ, cfg.rate_hz, stand_height=plan.params.trunk_height, **(sim_kw or {}))
    t_end = SETTLE_S + float(plan.t[-1]) + tail  # [s] sim time: the walk and this long after it
    return run_episode(ctrl, backend, start_time=SETTLE_S, end_time=t_end, pushes=pushes, tick_hook=tick_hook,
                       post_hook=post_hook, goal_xy=np.asarray(plan.trunk_pos[-1, :2]))
