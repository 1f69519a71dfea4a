"""A plan made ready for the tick, off the control thread (thesis eq. 5.10-5.16).

:class:`Prepared` holds what a config or reference change needs: the preview gains (eq. 5.16's
K_s, K_x, G of the output row D), the reference on the control grid, the model mismatch
``ε = p_ref - p_plan`` and its increments Δε, F[k] of eq. (5.10), r[k] of eq. (5.11), the offset
E, the ZMP the law aims at (with the edge margin) and the walk aids' contact tables.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from heeltoe_controller.controller_config import DEFAULT_STAND_HEIGHT, ControllerConfig, ControllerError, plan_model_conflict
from heeltoe_controller.preview_control import PreviewGains, gain_synthesis, offset_e, output_row
from heeltoe_controller.reference import ReferenceGrid, ReferenceTrajectory
from heeltoe_controller.stabilizer import ContactGeometry, edge_margin
from heeltoe_model.robot import RobotParams

PlanZmp = Callable[[ReferenceTrajectory, ReferenceGrid, str], np.ndarray]


@dataclass(frozen=True)
class Prepared:
    """Everything a config/reference change needs, computed off the control tick
    (:meth:`PreviewController.prepare`) and swapped in at once (:meth:`PreviewController.apply`)."""

    config: ControllerConfig
    reference: ReferenceTrajectory | None
    gains: PreviewGains
    grid: ReferenceGrid | None
    eps: np.ndarray | None  # (K, 2) ε = p_ref - p_3m(plan) [m] on the grid
    deps: np.ndarray | None  # (K, 2) Δε[k] = ε[k] - ε[k-1] (Δε[0] = 0: at rest before the walk)
    F: np.ndarray | None  # (K, 2) F[k] of eq. (5.10) [m]
    r: np.ndarray | None  # (K, 2) r[k] = p_ref - E - F (eq. 5.11's p_base^ref) [m]
    E: np.ndarray  # (2,)
    trunk_height: float  # h used in D [m]
    synthesis_ms: float  # time the gain synthesis took [ms]
    zmp_ctrl: np.ndarray | None = None  # (K, 2) the ZMP the preview law aims at: p_ref + edge margin [m]
    contact: ContactGeometry | None = None  # the walk aids' per-plan tables on the grid


def prepare_plan(robot: RobotParams, config: ControllerConfig, ref: object, plan_zmp: PlanZmp) -> Prepared:
    """The :class:`Prepared` of ``ref`` (a ReferenceTrajectory or None: stand) under ``config``.

    D from the output row at the plan's trunk height, the gains of eq. (5.16) by ``config.riccati``,
    and on the control grid (padded by the preview horizon): ``F = p_plan - D X_ref - E``
    (eq. 5.10; ``plan_zmp`` gives p_plan for ``config.plan_zmp_model``), ``r = p_ref - E - F``
    (eq. 5.11), ``ε = r - D X_ref`` plus the edge margin, and Δε.  ControllerError for a reference
    of the wrong type or one whose trunk model contradicts ``plan_zmp_model``.
    """
    if ref is not None and not isinstance(ref, ReferenceTrajectory):
        raise ControllerError(f"reference must be a ReferenceTrajectory or None, got {type(ref).__name__}")
    why = plan_model_conflict(config, ref)
    if why:
        raise ControllerError(why)
    h = ref.trunk_height if ref is not None else DEFAULT_STAND_HEIGHT
    d = output_row(robot, h, feet_follow_trunk=config.output_row == "thesis")
    t_start = time.perf_counter()
    gains = gain_synthesis(
        config.dt, config.preview_steps, d, config.zmp_weight, config.jerk_weight, method=config.riccati
    )
    ms = (time.perf_counter() - t_start) * 1e3
    E = offset_e(robot)
    grid = eps = deps = F = r = None
    if ref is not None:
        grid = ref.grid(config.dt, pad_steps=config.preview_steps + 2)
        X_pos = grid.trunk_pos[:, :2]
        X_acc = grid.trunk_acc[:, :2]
        DX = d[0] * X_pos + d[2] * X_acc  # D X_ref per axis
        F = plan_zmp(ref, grid, config.plan_zmp_model) - DX - E
        r = grid.zmp - E - F
        eps = r - DX  # = p_ref - p_3m(plan)
        zmp_ctrl = grid.zmp
        if config.zmp_edge_margin > 0.0:
            m = edge_margin(robot, grid, config.zmp_edge_margin)
            eps = eps + m
            zmp_ctrl = grid.zmp + m
        deps = np.diff(eps, axis=0, prepend=eps[:1])
        contact = ContactGeometry.from_grid(robot, grid, zmp_ctrl)
        return Prepared(config, ref, gains, grid, eps, deps, F, r, E, h, ms, zmp_ctrl, contact)
    return Prepared(config, ref, gains, grid, eps, deps, F, r, E, h, ms)
