"""Support polygons and ZMP bounds per phase (thesis section 3.2, eq. 3.4-3.13).

All coordinates are in ``odom`` (REP-103: y left; the thesis' y points right, so every y of
the thesis is negated: its left foot at y = -w/2 is ours at +w/2).  Polygons are arrays of
CCW vertices, shape (K, 2) [m]; they are constant over a phase.

Single support (eq. 3.4-3.5, 3.9-3.10)
    the support foot's sole rectangle: x ∈ [x_s - η l_f, x_s + (1 - η) l_f] (heel .. toe),
    y ∈ [y_s - u/2, y_s + u/2].  (3.9's x_lower = x_right((2i-2) t_s) is a typo for
    x_right((2i-1) t_s), see :mod:`heeltoe_planner.gait`.)

Double support (eq. 3.6-3.8, 3.11-3.13)
    time-domain bounds: x_lower = toe of the rear foot, x_upper = heel of the front foot,
    y ∈ [min(y_rear, y_front) - u/2, max(...) + u/2].  In the x-y plane the thesis bounds y by
    two straight lines through the ends of the two vertical edges x = x_lower and x = x_upper;
    with y_lower / y_upper of 3.7 this literally reads "through (x_upper, y_upper) and
    (x_lower, y_upper)", a horizontal line, but the formula (3.8) is

        y^(2)_upper(x) = [w x - w/2 (x_u + x_l) + u/2 (x_u - x_l)] / (x_u - x_l)

    whose values are y^(2)_upper(x_l) = -w/2 + u/2 and y^(2)_upper(x_u) = w/2 + u/2 (and
    y^(2)_lower = the same line shifted by -u): the lines join the rear foot's toe edge
    (x_l, y ∈ [-w/2 - u/2, -w/2 + u/2], thesis y) to the front foot's heel edge (x_u,
    y ∈ [w/2 - u/2, w/2 + u/2]).  So the parallelogram is the convex hull of the rear toe
    edge and the front heel edge: the two edges in contact while the rear foot rolls over its
    toe and the front foot over its heel (section 2.3.5).  (3.13), for the second double
    support, where the front foot is on the other side, keeps the slope +w and only swaps the
    ±u/2 terms; its lines do not pass through the edge end points.  The slope must change sign
    with the side of the front foot: y^(4)_upper/lower(x) = [-w x + w/2 (x_u + x_l) ± u/2
    (x_u - x_l)] / (x_u - x_l) in the thesis' y, i.e. again the hull of the two edges.  This
    module builds that hull directly, which is (3.8) and corrected (3.13) on either side.

    The closing step DS_N puts the left foot next to the right one (eq. 3.1-3.2, both at
    (N - 1) l_step), so "rear toe" and "front heel" are at the same x and the thesis' x_lower
    exceeds x_upper.  That step does not move the body forward, the rear foot has no reason to
    roll onto its toe: its polygon is the hull of the complete rear foot and the front foot's
    heel edge (what :mod:`heeltoe_planner.zmp_interpolation` assumes; tell the transition model).

Start / end phases: the convex hull of both flat feet.

mode "thesis" (default): as above.  mode "hull": every double support is the convex hull of
both complete (flat) feet (the flat-foot baseline, and a superset of the "thesis" polygon).

:func:`zmp_bounds` gives the time-domain bounds (3.4)-(3.12) as the bounding box of the
"thesis" polygon: for SS and DS_k (k < N) exactly the thesis' x_lower, x_upper, y_lower,
y_upper; for the start, end and closing phases the box of their polygon.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from types import SimpleNamespace
from typing import Any

import numpy as np

from heeltoe_model.footstep import Footstep
from heeltoe_model.polygon import convex_hull
from heeltoe_model.walk_params import PlanningError
from heeltoe_planner.gait import Gait, Phase

MODES = ("thesis", "hull")


def _check_mode(mode: str) -> None:
    if mode not in MODES:
        raise PlanningError(f"support polygon mode = {mode!r} must be one of {MODES}")


def phase_polygon(gait: Gait, phase: Phase, mode: str = "thesis") -> np.ndarray:
    """The support polygon of ``phase`` (constant over the phase), CCW vertices (K, 2) [m]."""
    _check_mode(mode)
    robot = gait.robot
    if phase.kind == "ss":
        foot = phase.support_foot
        assert foot is not None
        return foot.corners(robot)
    sole = (float(robot.heel_offset), float(robot.toe_offset), float(robot.foot_width))
    if phase.kind in ("start", "end") or mode == "hull":
        return _hull_polygon(tuple(phase.feet.values()), None, False, sole)
    assert phase.rear is not None and phase.front is not None
    return _hull_polygon((phase.rear,), phase.front, phase.last_step, sole)


@lru_cache(maxsize=1024)
def _hull_polygon(
    feet: tuple[Footstep, ...], front: Footstep | None, last_step: bool, sole: tuple[float, float, float]
) -> np.ndarray:
    """The hull of the soles ``feet`` (``front`` None), or of a DS: the rear foot's toe edge (its
    whole sole if ``last_step``) and the front foot's heel edge; ``sole`` = (heel_offset,
    toe_offset, foot_width) [m].  Cached (the same footsteps recur in every re-plan and online
    update): the result is read-only."""
    geom: Any = SimpleNamespace(heel_offset=sole[0], toe_offset=sole[1], foot_width=sole[2])
    if front is None:
        out = convex_hull(np.vstack([f.corners(geom) for f in feet]))
    else:
        rear = feet[0]
        rear_part = rear.corners(geom) if last_step else rear.toe_edge(geom)
        out = convex_hull(np.vstack([rear_part, front.heel_edge(geom)]))
    out.flags.writeable = False
    return out


def phase_polygons(gait: Gait, mode: str = "thesis") -> list[np.ndarray]:
    """:func:`phase_polygon` of every phase of ``gait`` (cached per gait and mode)."""
    _check_mode(mode)
    return list(_cached_polygons(gait, mode))


@lru_cache(maxsize=32)
def _cached_polygons(gait: Gait, mode: str) -> tuple[np.ndarray, ...]:
    return tuple(phase_polygon(gait, ph, mode) for ph in gait.phases)


def support_polygon(gait: Gait, t: float, mode: str = "thesis") -> np.ndarray:
    """The support polygon at plan time t [s], CCW vertices (K, 2) [m]."""
    _check_mode(mode)
    return _cached_polygons(gait, mode)[int(gait.phase_index(float(t)))]


@lru_cache(maxsize=32)
def _edge_tables(
    gait: Gait, mode: str, phases: tuple[int, ...] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per phase, padded to K_max edges: start points a, edge vectors e, lengths, valid, area>0.
    ``phases``: only these phases' polygons (the others' rows stay empty); None: all."""
    if phases is None:
        polys: dict[int, np.ndarray] = dict(enumerate(_cached_polygons(gait, mode)))
    else:
        polys = {k: phase_polygon(gait, gait.phases[k], mode) for k in phases}
    k_max = max(max((len(p) for p in polys.values()), default=1), 1)
    n_ph = len(gait.phases)
    a = np.zeros((n_ph, k_max, 2))
    e = np.zeros((n_ph, k_max, 2))
    valid = np.zeros((n_ph, k_max), dtype=bool)
    has_area = np.zeros(n_ph, dtype=bool)
    for i, poly in polys.items():
        if len(poly) >= 3:
            k = len(poly)
            a[i, :k] = poly
            e[i, :k] = np.concatenate((poly[1:], poly[:1])) - poly  # np.roll(poly, -1, axis=0) - poly
            has_area[i] = True
        elif len(poly) == 2:
            k = 1
            a[i, 0] = poly[0]
            e[i, 0] = poly[1] - poly[0]
        else:
            k = 1
            a[i, 0] = poly[0]
        valid[i, :k] = True
    length = np.hypot(e[..., 0], e[..., 1])
    return a, e, length, valid, has_area


def signed_distances(gait: Gait, t: np.ndarray, points: np.ndarray, mode: str = "thesis") -> np.ndarray:
    """Vectorised :func:`signed_distance`: t (N,), points (N, 2) -> (N,) [m], > 0 inside.

    Same definition as :func:`heeltoe_model.polygon.polygon_signed_distance` with each point's phase polygon.
    """
    _check_mode(mode)
    t_arr = np.atleast_1d(np.asarray(t, dtype=float))
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if pts.shape != (len(t_arr), 2):
        raise PlanningError(f"points shape {pts.shape} must be ({len(t_arr)}, 2) to match t")
    idx = np.asarray(gait.phase_index(t_arr))
    # only the polygons of the phases the samples fall in (a continued plan asks for its tail)
    present = tuple(int(k) for k in np.unique(idx))
    a_all, e_all, len_all, valid_all, area_all = _edge_tables(gait, mode, None if len(present) == len(gait.phases) else present)
    px, py = np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1])
    # one edge slot at a time on (N,) columns (the same arithmetic as on (N, K, 2) arrays,
    # without their large temporaries)
    inside = np.full(len(t_arr), np.inf)
    seg = np.full(len(t_arr), np.inf)
    safe_len_all = np.where(len_all > 0.0, len_all, 1.0)
    safe_len2_all = np.where(len_all > 0.0, len_all**2, 1.0)
    for k in range(a_all.shape[1]):
        valid = valid_all[idx, k]
        ex, ey = e_all[idx, k, 0], e_all[idx, k, 1]
        rx, ry = px - a_all[idx, k, 0], py - a_all[idx, k, 1]
        inside = np.minimum(inside, np.where(valid, (ex * ry - ey * rx) / safe_len_all[idx, k], np.inf))
        s = np.clip((rx * ex + ry * ey) / safe_len2_all[idx, k], 0.0, 1.0)
        dx, dy = rx - s * ex, ry - s * ey
        seg = np.minimum(seg, np.where(valid, np.hypot(dx, dy), np.inf))
    inside_d = np.where(area_all[idx], inside, -np.inf)
    return np.where(inside_d >= 0.0, inside_d, -seg)


def signed_distance(gait: Gait, t: float, point_xy: np.ndarray, mode: str = "thesis") -> float:
    """Signed distance of one point (2,) to the support polygon at t [m], > 0 inside."""
    return float(signed_distances(gait, np.array([float(t)]), np.asarray(point_xy, dtype=float).reshape(1, 2), mode)[0])


def zmp_bounds_array(gait: Gait, t: np.ndarray) -> np.ndarray:
    """Time-domain ZMP bounds (eq. 3.4-3.12) at t (N,) -> (4, N): x_lower, x_upper, y_lower, y_upper [m]."""
    polys = _cached_polygons(gait, "thesis")
    boxes = np.array([[p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max()] for p in polys])
    idx = np.asarray(gait.phase_index(np.atleast_1d(np.asarray(t, dtype=float))))
    return boxes[idx].T


def zmp_bounds(gait: Gait, t: float) -> tuple[float, float, float, float]:
    """Time-domain ZMP bounds (x_lower, x_upper, y_lower, y_upper) at t, eq. 3.4-3.12 [m]."""
    b = zmp_bounds_array(gait, np.array([float(t)]))[:, 0]
    return float(b[0]), float(b[1]), float(b[2]), float(b[3])


def thesis_ds_lines(gait: Gait, phase: Phase) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """Eq. (3.8) / corrected (3.13) in REP-103 y: the DS bound lines y_upper(x), y_lower(x) [m].

    Both join the ends of the rear toe edge (at x_l = rear toe) to the ends of the front heel
    edge (at x_u = front heel): y_upper/lower(x) = y_rear ± u/2 + (y_front - y_rear)
    (x - x_l) / (x_u - x_l).  For the thesis' first DS (rear foot at thesis-y -w/2, front at
    +w/2) this is (3.8) term by term.  Reference for tests; the polygons are built as hulls.
    """
    if phase.kind != "ds" or phase.rear is None or phase.front is None:
        raise PlanningError(f"phase {phase.index} ({phase.kind}) is not a double support")
    rear, front, robot = phase.rear, phase.front, gait.robot
    x_l = rear.toe_x(robot)
    x_u = front.heel_x(robot)
    half_u = 0.5 * robot.foot_width
    slope = (front.y - rear.y) / (x_u - x_l)

    def y_upper(x: np.ndarray) -> np.ndarray:
        return rear.y + half_u + slope * (np.asarray(x, dtype=float) - x_l)

    def y_lower(x: np.ndarray) -> np.ndarray:
        return rear.y - half_u + slope * (np.asarray(x, dtype=float) - x_l)

    return y_upper, y_lower
