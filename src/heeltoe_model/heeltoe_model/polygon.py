"""Convex polygons in the ground plane: the convex hull of points and the signed distance to it.

Polygons are arrays of CCW vertices, shape (K, 2) [m] (the support polygons of
:mod:`heeltoe_planner.support_polygon`, thesis section 3.2, and the controller's step
adjustment build on these two functions).
"""

from __future__ import annotations

import numpy as np

from heeltoe_model.walk_params import PlanningError

HULL_SNAP = 1e-12  # [m] coordinates are rounded to this grid before the hull (merges near-duplicates)


def convex_hull(points: np.ndarray, *, snap: str = "grid", turn_tol: float = 0.0) -> np.ndarray:
    """Convex hull (Andrew's monotone chain), CCW, collinear points dropped, shape (K, 2).

    Points are first snapped to a 1e-12 m grid, so that corners differing only by rounding
    (e.g. two feet at x and x + 1e-15) merge instead of making spurious sliver turns.
    ``snap="grid"`` (the planner's and the controller's): ``round(x / 1e-12) * 1e-12``;
    ``snap="decimals"`` (the run metrics', :mod:`heeltoe_walk.metrics.support`): ``round(x, 12)``
    (the two differ in the last bits).  A turn whose cross product is <= ``turn_tol`` [m^2] is
    dropped (collinear).  Fewer than 3 distinct points are returned as they are (a point, a segment).
    """
    raw = np.asarray(points, dtype=float).reshape(-1, 2)
    if snap == "grid":
        snapped = np.round(raw / HULL_SNAP) * HULL_SNAP
    elif snap == "decimals":
        snapped = np.round(raw, 12)
    else:
        raise PlanningError(f"convex_hull snap = {snap!r} must be 'grid' or 'decimals'")
    pts = np.unique(snapped, axis=0)  # sorted by x, then y
    if len(pts) <= 2:
        return pts

    lower = _monotone_chain(pts, turn_tol)
    upper = _monotone_chain(pts[::-1], turn_tol)
    return np.array(lower[:-1] + upper[:-1])


def _monotone_chain(pts: np.ndarray, turn_tol: float) -> list[np.ndarray]:
    """One half of Andrew's monotone chain over sorted points: each point is appended after
    dropping the last ones that would not make a strict left turn (cross product <= turn_tol)."""
    chain: list[np.ndarray] = []
    for p in pts:
        while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= turn_tol:
            chain.pop()
        chain.append(p)
    return chain


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """z of (a - o) × (b - o): > 0 for a left turn o -> a -> b."""
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def polygon_signed_distance(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Signed Euclidean distance of points (N, 2) to a convex CCW polygon (K, 2) [m].

    > 0 inside (the distance to the nearest edge), 0 on the boundary, < 0 outside (minus the
    distance to the polygon).  A degenerate polygon (a segment or a point, zero area) has no
    inside: the result is minus the distance to it.
    """
    poly = np.asarray(polygon, dtype=float)
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if len(poly) == 1:
        return -np.hypot(pts[:, 0] - poly[0, 0], pts[:, 1] - poly[0, 1])
    a = poly
    b = np.roll(poly, -1, axis=0)
    if len(poly) == 2:
        a, b = poly[:1], poly[1:]
    e = b - a  # (K, 2) edges
    length = np.hypot(e[:, 0], e[:, 1])
    rel_x = pts[:, 0:1] - a[None, :, 0]  # (N, K)
    rel_y = pts[:, 1:2] - a[None, :, 1]
    if len(poly) >= 3:
        # left normal of a CCW edge points inside
        d_line = (e[None, :, 0] * rel_y - e[None, :, 1] * rel_x) / length[None, :]
        inside_d = d_line.min(axis=1)
        if np.all(inside_d >= 0.0):
            return inside_d
    else:
        inside_d = np.full(len(pts), -np.inf)
    # distance to each edge segment for the points outside
    s = np.clip((rel_x * e[None, :, 0] + rel_y * e[None, :, 1]) / (length**2)[None, :], 0.0, 1.0)
    dx = rel_x - s * e[None, :, 0]
    dy = rel_y - s * e[None, :, 1]
    out_d = -np.sqrt(dx * dx + dy * dy).min(axis=1)
    return np.where(inside_d >= 0.0, inside_d, out_d)
