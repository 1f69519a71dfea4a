"""Support polygon geometry: the convex hull of the touching sole corners and a point's signed
distance to it (< 0 inside), per measured-ZMP tick of a walk."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from heeltoe_model import polygon
from heeltoe_msgs_py.contract import SIDES
from heeltoe_walk.metrics.sampling import nearest_index
from heeltoe_walk.metrics.thresholds import CONTACT_HEIGHT_M

HULL_TURN_TOL = 1e-15  # [m^2] a hull turn with a smaller cross product is collinear (dropped)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2), counter-clockwise, of (M, 2) points (Andrew's monotone chain):
    `heeltoe_model.polygon.convex_hull` with the metrics' options, coordinates
    rounded by ``round(x, 12)`` and turns with cross product <= 1e-15 dropped (what the recorded
    figures were computed with).  Degenerate inputs give 1 vertex (a point) or 2 (a segment)."""
    return polygon.convex_hull(points, snap="decimals", turn_tol=HULL_TURN_TOL)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    s = 0.0 if denom == 0.0 else float(np.clip((p - a) @ ab / denom, 0.0, 1.0))
    return float(np.linalg.norm(p - (a + s * ab)))


def polygon_signed_distance(point: np.ndarray, hull: np.ndarray) -> float:
    """Signed distance [m] of ``point`` to a convex CCW polygon: < 0 inside (depth), > 0 outside.

    An empty polygon gives +inf; a point or a segment (no interior) gives its distance >= 0."""
    p = np.asarray(point, dtype=float)[:2]
    k = len(hull)
    if k == 0:
        return math.inf
    if k == 1:
        return float(np.linalg.norm(p - hull[0]))
    if k == 2:
        return _segment_distance(p, hull[0], hull[1])
    edges = [(hull[i], hull[(i + 1) % k]) for i in range(k)]
    dist = min(_segment_distance(p, a, b) for a, b in edges)
    inside = all((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0 for a, b in edges)
    return -dist if inside else dist


def contact_region(corners: np.ndarray) -> np.ndarray:
    """The corners (of one loaded foot, (4, 3)) that touch: height within 3 mm of z = 0, else
    within 3 mm of the lowest corner (see the module docstring)."""
    z = corners[:, 2]
    touching = np.abs(z) <= CONTACT_HEIGHT_M
    if not np.any(touching):
        touching = z <= z.min() + CONTACT_HEIGHT_M
    return corners[touching, :2]


# ---------------------------------------------------------------------------------------


@dataclass
class SupportTicks:
    """The measured ZMP against the actual support polygon at each measured-ZMP tick of a window."""

    t: np.ndarray  # tick stamps [s]
    zmp_xy: np.ndarray  # (N, 2) measured ZMP [m]
    margin: np.ndarray  # signed distance to the polygon [m] (< 0 inside)
    bounds: np.ndarray  # (N, 4): x_min, x_max, y_min, y_max of the polygon (NaN when empty)
    polygons: list[np.ndarray]  # hull per tick


def support_ticks(
    zmp_t: np.ndarray,
    zmp: np.ndarray,
    js_t: np.ndarray,
    corners: Mapping[str, np.ndarray],
    contact: Mapping[str, np.ndarray],
    t0: float,
    t_end: float,
) -> SupportTicks:
    """The support polygon (hull of the contact regions of the loaded feet, at the joint-state
    tick nearest each measured-ZMP tick in [t0, t_end]) and the ZMP's signed distance to it."""
    in_window = (zmp_t >= t0 - 1e-9) & (zmp_t <= t_end + 1e-9)
    tick_t = zmp_t[in_window]
    zmp_xy = zmp[in_window, :2]
    ij = nearest_index(js_t, tick_t)
    margins = np.zeros(len(tick_t))
    bounds = np.full((len(tick_t), 4), np.nan)
    hulls: list[np.ndarray] = []
    for k, j in enumerate(ij):
        pts = [contact_region(corners[s][j]) for s in SIDES if contact[s][j]]
        hull = convex_hull(np.concatenate(pts)) if pts else np.zeros((0, 2))
        hulls.append(hull)
        margins[k] = polygon_signed_distance(zmp_xy[k], hull)
        if len(hull):
            bounds[k] = (hull[:, 0].min(), hull[:, 0].max(), hull[:, 1].min(), hull[:, 1].max())
    return SupportTicks(t=tick_t, zmp_xy=zmp_xy, margin=margins, bounds=bounds, polygons=hulls)
