"""The gait of a footstep list with yaw (issue #14; thesis section 2.3 and eq. 4.1-4.2 generalised).

The thesis' timeline (start, SS_k / DS_k per footstep, end) with the footsteps taken from the
list: :func:`check_footsteps` refuses, with the reason, what the legs can't do (yaw between the
feet, feet crossing or colliding at landing or during the swing, steps too long or too wide);
:func:`rolling_transitions` solves eq. (4.1)-(4.2) per DS for the forward distance between the
sole frames (in the feet's mean heading) and rolls heel-toe when it is at least
``MIN_HEEL_TOE_STEP``; :func:`mark_flat_ds` marks the other DS phases ``last_step`` (the rear
foot stays flat, like the thesis' closing step).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError, WalkParams
from heeltoe_planner.gait import Gait, step_timeline
from heeltoe_planner.swing import (
    cycloid,
)
from heeltoe_planner.transition import TransitionSolution, solve_transitions

MIN_HEEL_TOE_STEP = 0.3  # [m] shortest forward step that rolls heel-toe (verified gait range 0.3-0.6 m)
FOOT_CLEARANCE = 0.01  # [m] smallest gap between the two soles (landing and swing)
SWING_CHECK_SAMPLES = 11  # swing poses checked for a collision with the stance foot


def _sigma(side: str) -> float:
    return 1.0 if side == LEFT else -1.0


def stand_feet(params: WalkParams) -> dict[str, Footstep]:
    """The stand pose's footsteps: both feet at x = 0, y = ±w/2, yaw 0 (eq. 3.3)."""
    return {LEFT: Footstep(0.0, 0.5 * params.step_width, 0.0, LEFT), RIGHT: Footstep(0.0, -0.5 * params.step_width, 0.0, RIGHT)}


def relative_pose(a: Footstep, b: Footstep) -> tuple[float, float, float]:
    """(forward, lateral, yaw) of footstep ``b`` in the sole frame of ``a`` [m, m, rad]."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    dx, dy = b.x - a.x, b.y - a.y
    return c * dx + s * dy, -s * dx + c * dy, b.yaw - a.yaw


def _separated(p: np.ndarray, q: np.ndarray, gap: float) -> bool:
    """True if the convex polygons p, q (K, 2) are at least ``gap`` apart along some edge normal."""
    for poly in (p, q):
        e = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack((e[:, 1], -e[:, 0]))
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        for n in normals:
            a, b = p @ n, q @ n
            if a.min() - b.max() >= gap or b.min() - a.max() >= gap:
                return True
    return False


def _separated_swing(
    stance: np.ndarray, a: Footstep, b: Footstep, taus: np.ndarray, robot: RobotParams, gap: float
) -> np.ndarray:
    """:func:`_separated` of the stance sole (K, 2) and the swing sole at each ``taus`` (J,) of
    the swing from ``a`` to ``b`` (:func:`_swing_pose`), all at once: (J,) bool."""
    c = cycloid(np.asarray(taus, dtype=float))[0]
    x, y, yaw = a.x + (b.x - a.x) * c, a.y + (b.y - a.y) * c, a.yaw + (b.yaw - a.yaw) * c
    h, t, hw = robot.heel_offset, robot.toe_offset, 0.5 * robot.foot_width
    local = np.array([[h, -hw], [t, -hw], [t, hw], [h, hw]])
    cy, sy = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    swing = np.stack([x[:, None] + cy * local[:, 0] - sy * local[:, 1], y[:, None] + sy * local[:, 0] + cy * local[:, 1]], axis=2)
    polys = np.concatenate([np.broadcast_to(stance, swing.shape), swing], axis=1)  # (J, 2K, 2): edges of both
    k = stance.shape[0]
    ea, eb = polys[:, :k], polys[:, k:]
    e = np.concatenate([np.roll(ea, -1, axis=1) - ea, np.roll(eb, -1, axis=1) - eb], axis=1)
    normals = np.stack([e[..., 1], -e[..., 0]], axis=2)
    normals /= np.linalg.norm(normals, axis=2)[..., None]
    pa = np.einsum("kd,jnd->jkn", stance, normals)  # (J, K, 2K): stance corners on every normal
    pb = np.einsum("jkd,jnd->jkn", swing, normals)
    gap_ab = pa.min(axis=1) - pb.max(axis=1)
    gap_ba = pb.min(axis=1) - pa.max(axis=1)
    return np.any((gap_ab >= gap) | (gap_ba >= gap), axis=1)


def _swing_pose(a: Footstep, b: Footstep, tau: float) -> Footstep:
    c = float(cycloid(np.array([tau]))[0][0])
    return Footstep(a.x + (b.x - a.x) * c, a.y + (b.y - a.y) * c, a.yaw + (b.yaw - a.yaw) * c, a.side)


def check_footsteps(
    steps: Sequence[Footstep], start: Mapping[str, Footstep], params: WalkParams, robot: RobotParams
) -> None:
    """Refuse (:class:`InfeasibleGaitError` naming the step, the value and the limit) a footstep
    list the legs can't walk: non-finite values, unknown sides, the same foot twice in a row,
    yaw between the feet beyond ``max_step_yaw``, a step forward or backward longer than
    ``step_length``, a stance wider than ``step_width + max_lateral_step``, feet that cross
    (the left foot right of the right one) or come closer than ``FOOT_CLEARANCE`` at landing or
    at any of ``SWING_CHECK_SAMPLES`` poses of the swing (the soles' rectangles in odom).
    Yaws are taken as given, not wrapped: a list must keep them continuous (a foot turning from
    3.1 to -3.1 rad would swing through 6.2 rad and is refused)."""
    cur = dict(start)
    for side in (LEFT, RIGHT):
        if side not in cur or cur[side].side != side:
            raise PlanningError(f"start must give the {side} footstep with side {side!r}")
    prev: str | None = None
    max_width = params.step_width + params.max_lateral_step
    for k, f in enumerate(steps, start=1):
        if not isinstance(f, Footstep):
            raise PlanningError(f"step {k}: {f!r} is not a Footstep")
        if f.side not in (LEFT, RIGHT):
            raise PlanningError(f"step {k}: side = {f.side!r} must be 'l_' or 'r_'")
        if not all(math.isfinite(v) for v in (f.x, f.y, f.yaw)):
            raise PlanningError(f"step {k}: footstep {f} must be finite")
        if f.side == prev:
            raise InfeasibleGaitError(f"step {k}: the {f.side} foot steps twice in a row (the feet must alternate)")
        prev = f.side
        other = RIGHT if f.side == LEFT else LEFT
        stance = cur[other]
        fwd, lat, dyaw = relative_pose(stance, f)
        sg = _sigma(f.side)
        if abs(dyaw) > params.max_step_yaw + 1e-12:
            raise InfeasibleGaitError(
                f"step {k}: yaw between the feet {dyaw:.4f} rad exceeds max_step_yaw = {params.max_step_yaw} rad "
                f"(hip yaw range: each leg takes half; yaws must be continuous, not wrapped)"
            )
        if abs(fwd) > params.step_length + 1e-9:
            raise InfeasibleGaitError(
                f"step {k}: the {f.side} foot lands {fwd:.4f} m {'ahead of' if fwd > 0 else 'behind'} the stance foot; "
                f"step_length = {params.step_length} m is the longest step (out of reach)"
            )
        if sg * lat <= 0.0:
            raise InfeasibleGaitError(
                f"step {k}: the {f.side} foot would cross the stance foot (lateral {lat:.4f} m in its frame)"
            )
        if sg * lat > max_width + 1e-9:
            raise InfeasibleGaitError(
                f"step {k}: stance width {sg * lat:.4f} m exceeds step_width + max_lateral_step = {max_width:.4f} m "
                "(out of reach)"
            )
        poly_stance = stance.corners(robot)
        taus = np.linspace(0.0, 1.0, SWING_CHECK_SAMPLES)[1:]
        sep = _separated_swing(poly_stance, cur[f.side], f, taus, robot, FOOT_CLEARANCE)
        if not np.all(sep):
            tau = float(taus[int(np.argmin(sep))])
            raise InfeasibleGaitError(
                f"step {k}: the {f.side} foot would collide with the stance foot "
                f"({'at landing' if tau == 1.0 else f'during the swing, τ = {tau:.1f}'}; soles closer than "
                f"{FOOT_CLEARANCE} m)"
            )
        cur[f.side] = f


def footstep_gait(
    steps: Sequence[Footstep],
    params: WalkParams,
    robot: RobotParams,
    start: Mapping[str, Footstep] | None = None,
    *,
    checked_from: int = 0,
) -> Gait:
    """Phase timeline (section 2.3) of a footstep list: start, SS_k / DS_k per step, end.

    ``last_step`` marks the final SS / DS (the closing step, like :func:`plan_gait`).  The
    Gait's ``params`` are the caller's (its ``n_steps`` is not used; ``len(steps)`` is).
    ``checked_from``: the first ``checked_from`` steps are already walked (a continuation,
    :mod:`heeltoe_planner.continuation`) and are not checked against ``params`` again."""
    start = stand_feet(params) if start is None else dict(start)
    cur0 = dict(start)
    for f in list(steps)[:checked_from]:
        cur0[f.side] = f
    check_footsteps(list(steps)[checked_from:], cur0, params, robot)
    if not steps:
        raise PlanningError("a footstep plan needs at least one step")
    return step_timeline(steps, start, params, robot)


def forward_distance(rear: Footstep, front: Footstep) -> float:
    """Distance of the front sole frame ahead of the rear one along the feet's mean heading [m]."""
    psi = 0.5 * (rear.yaw + front.yaw)
    return math.cos(psi) * (front.x - rear.x) + math.sin(psi) * (front.y - rear.y)


def rolling_transitions(
    gait: Gait, robot: RobotParams, heel_toe: bool, max_foot_pitch: float | None
) -> dict[int, TransitionSolution]:
    """Phase index -> eq. (4.1)-(4.2) solution for every DS that rolls heel-toe (see module doc)."""
    out: dict[int, TransitionSolution] = {}
    if not heel_toe:
        return out
    cache: dict[float, TransitionSolution | None] = {}
    for ph in gait.phases:
        if ph.kind != "ds" or ph.last_step:
            continue
        assert ph.rear is not None and ph.front is not None
        d = forward_distance(ph.rear, ph.front)
        if d < MIN_HEEL_TOE_STEP:
            continue
        key = round(d, 12)
        if key not in cache:
            try:
                cache[key] = solve_transitions(robot, d, gait.params.trunk_height, max_foot_pitch)
            except InfeasibleGaitError:
                cache[key] = None
        sol = cache[key]
        if sol is not None:
            out[ph.index] = sol
    return out


def mark_flat_ds(gait: Gait, rolling: Mapping[int, TransitionSolution]) -> Gait:
    """The gait with every DS that does not roll marked ``last_step`` (rear foot flat: its polygon
    is the hull of the rear sole and the front heel edge, :func:`support_polygon.phase_polygon`)."""
    from dataclasses import replace

    phases = [
        replace(ph, last_step=True) if ph.kind == "ds" and ph.index not in rolling else ph for ph in gait.phases
    ]
    return Gait(params=gait.params, robot=gait.robot, footsteps=gait.footsteps, phases=phases, boundaries=gait.boundaries)
