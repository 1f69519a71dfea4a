"""Tests of heeltoe_planner.support_polygon: polygons, signed distance, bounds (eq. 3.4-3.13)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_model.footstep import LEFT, RIGHT
from heeltoe_model.polygon import polygon_signed_distance
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_planner.gait import plan_gait
from heeltoe_planner.support_polygon import (
    phase_polygon,
    phase_polygons,
    signed_distance,
    signed_distances,
    support_polygon,
    thesis_ds_lines,
    zmp_bounds,
)

ROBOT = load_robot()
P = WalkParams()
GAIT = plan_gait(P, ROBOT)
U, LF, W = ROBOT.foot_width, ROBOT.foot_length, P.step_width


def test_single_support_polygon_is_support_foot() -> None:
    """SS_1 (left support, eq. 3.4-3.5 mirrored): x ∈ [-η l_f, (1-η) l_f], y ∈ [w/2 - u/2, w/2 + u/2]."""
    poly = support_polygon(GAIT, P.start_time + 0.1)
    assert poly[:, 0].min() == pytest.approx(-0.5 * LF) and poly[:, 0].max() == pytest.approx(0.5 * LF)
    assert poly[:, 1].min() == pytest.approx(0.5 * (W - U)) and poly[:, 1].max() == pytest.approx(0.5 * (W + U))
    # hand-computed: the left foot's centre is u/2 from the long edges; 0.2 m left of the outer edge is outside
    assert signed_distance(GAIT, 1.0, [0.0, 0.115]) == pytest.approx(0.0735)
    assert signed_distance(GAIT, 1.0, [0.0, 0.1885 + 0.2]) == pytest.approx(-0.2)
    assert signed_distance(GAIT, 1.0, [0.112 + 0.03, 0.1885 + 0.04]) == pytest.approx(-0.05)  # 3-4-5 from the corner


def test_double_support_parallelogram_vertices() -> None:
    """DS_1 is the hull of the left toe edge (x = 0.112) and the right heel edge (x = 0.6 - 0.112)."""
    ds = GAIT.phases[2]
    poly = phase_polygon(GAIT, ds)
    want = {(0.112, 0.0415), (0.112, 0.1885), (0.488, -0.0415), (0.488, -0.1885)}
    assert {(round(x, 6), round(y, 6)) for x, y in poly} == want
    # hand-computed: the centre (0.3, 0) is (u/2) Δ / sqrt(Δ² + w²) from the slanted edges, Δ = 0.376
    delta = 0.376
    assert signed_distance(GAIT, ds.t0, [0.3, 0.0]) == pytest.approx(0.0735 * delta / math.hypot(delta, W))
    # just behind the rear toe edge is outside the thesis polygon but inside the flat-feet hull
    assert signed_distance(GAIT, ds.t0, [0.10, 0.1]) == pytest.approx(-0.012)
    assert signed_distance(GAIT, ds.t0, [0.10, 0.1], mode="hull") > 0.0


def literal_eq_3_8(x: np.ndarray, x_u: float, x_l: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (3.8) as printed, thesis y (pointing right)."""
    den = x_u - x_l
    up = (W * x - 0.5 * W * (x_u + x_l) + 0.5 * U * (x_u - x_l)) / den
    lo = (W * x - 0.5 * W * (x_u + x_l) - 0.5 * U * (x_u - x_l)) / den
    return up, lo


def test_first_double_support_matches_eq_3_8() -> None:
    """The first DS's boundary lines equal eq. 3.8 with y mirrored (thesis upper = our lower)."""
    ds = GAIT.phases[2]  # first DS of POG 1: right foot in front
    x_l, x_u = 0.5 * LF, P.step_length - 0.5 * LF
    x = np.linspace(x_l, x_u, 7)
    up, lo = literal_eq_3_8(x, x_u, x_l)
    ours_up, ours_lo = thesis_ds_lines(GAIT, ds)
    np.testing.assert_allclose(ours_lo(x), -up, atol=1e-12)
    np.testing.assert_allclose(ours_up(x), -lo, atol=1e-12)
    # and the polygon's boundary is on those lines
    sd = signed_distances(GAIT, np.full(len(x), ds.t0 + 0.01), np.column_stack([x, ours_up(x)]))
    np.testing.assert_allclose(sd, 0.0, atol=1e-12)


def test_second_double_support_corrected_eq_3_13() -> None:
    """The second DS needs 3.13 with the slope sign flipped: the printed 3.13 misses the edge end points."""
    ds = GAIT.phases[4]  # second DS of POG 1: left foot in front
    x_l, x_u = P.step_length + 0.5 * LF, 2 * P.step_length - 0.5 * LF
    den = x_u - x_l
    printed_up = (W * x_l - 0.5 * W * (x_u + x_l) - 0.5 * U * den) / den
    printed_lo = (W * x_l - 0.5 * W * (x_u + x_l) + 0.5 * U * den) / den
    rear_edge_ends = (0.5 * W + 0.5 * U, 0.5 * W - 0.5 * U)  # thesis y (right +) of the rear right toe edge
    # the printed lines pass the rear toe x on the other (left) foot's side: they miss the edge
    assert all(abs(y - e) > 0.05 for y in (printed_up, printed_lo) for e in rear_edge_ends)
    x = np.linspace(x_l, x_u, 5)
    corrected_up = (-W * x + 0.5 * W * (x_u + x_l) + 0.5 * U * den) / den
    corrected_lo = (-W * x + 0.5 * W * (x_u + x_l) - 0.5 * U * den) / den
    ours_up, ours_lo = thesis_ds_lines(GAIT, ds)
    np.testing.assert_allclose(ours_up(x), -corrected_lo, atol=1e-12)
    np.testing.assert_allclose(ours_lo(x), -corrected_up, atol=1e-12)


def thesis_x(side: str, k: int) -> float:
    """x_side(k t_s) of eq. 3.1-3.2 (position after k steps), at the sole point."""
    n, l = P.n_steps, P.step_length
    if side == LEFT:
        return 2 * l * sum(1 for i in range(1, n // 2) if 2 * i <= k) + (l if k >= n else 0.0)
    return 2 * l * sum(1 for i in range(1, n // 2) if 2 * i + 1 <= k) + (l if k >= 1 else 0.0)


def test_time_domain_bounds_eq_3_4_to_3_12() -> None:
    """zmp_bounds equals eq. 3.4-3.12 (typos corrected, heel = sole x - η l_f, y mirrored) for every POG."""
    heel = -0.5 * LF
    for i in range(1, P.n_steps // 2 + 1):
        t_off = P.start_time + 2 * (i - 1) * P.step_time
        # 3.4-3.5: single support of the left foot
        xl = thesis_x(LEFT, 2 * i - 2) + heel
        assert zmp_bounds(GAIT, t_off + 0.1) == pytest.approx((xl, xl + LF, 0.5 * (W - U), 0.5 * (W + U)))
        # 3.6-3.7: first double support
        b = zmp_bounds(GAIT, t_off + P.t_ss + 0.01)
        expected = (thesis_x(LEFT, 2 * i - 2) + heel + LF, thesis_x(RIGHT, 2 * i - 1) + heel, -0.5 * (W + U), 0.5 * (W + U))
        assert b == pytest.approx(expected)
        # 3.9-3.10: single support of the right foot (x_lower = x_right((2i-1) t_s))
        xr = thesis_x(RIGHT, 2 * i - 1) + heel
        assert zmp_bounds(GAIT, t_off + P.step_time + 0.1) == pytest.approx((xr, xr + LF, -0.5 * (W + U), -0.5 * (W - U)))
        if i < P.n_steps // 2:
            # 3.11-3.12: second double support, front = left: x_u = x_left(2i t_s), x_l = x_right((2i-1) t_s) + l_f
            b = zmp_bounds(GAIT, t_off + P.step_time + P.t_ss + 0.01)
            assert b == pytest.approx((xr + LF, thesis_x(LEFT, 2 * i) + heel, -0.5 * (W + U), 0.5 * (W + U)))


def test_closing_double_support_polygon() -> None:
    """DS_N (feet side by side) is the hull of the whole rear (right) foot and the left heel edge."""
    ds = GAIT.phases[-2]
    assert ds.last_step
    poly = phase_polygon(GAIT, ds)
    x_n = (P.n_steps - 1) * P.step_length
    want = {(x_n - 0.112, -0.1885), (x_n + 0.112, -0.1885), (x_n + 0.112, -0.0415), (x_n - 0.112, 0.1885)}
    assert {(round(x, 6), round(y, 6)) for x, y in poly} == {(round(a, 6), round(b, 6)) for a, b in want}


def test_start_end_hull_of_both_feet() -> None:
    """Start and end phases: the hull of both flat feet (here a 0.224 x 0.377 m rectangle)."""
    for ph in (GAIT.phases[0], GAIT.phases[-1]):
        poly = phase_polygon(GAIT, ph)
        assert len(poly) == 4
        assert poly[:, 1].max() - poly[:, 1].min() == pytest.approx(W + U)
        assert poly[:, 0].max() - poly[:, 0].min() == pytest.approx(LF)


def test_polygons_convex_ccw() -> None:
    """Every phase polygon (both modes) is convex with CCW orientation."""
    for mode in ("thesis", "hull"):
        for poly in phase_polygons(GAIT, mode):
            e = np.roll(poly, -1, axis=0) - poly
            cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
            assert np.all(cross > 0.0)


def test_hull_contains_thesis_polygon() -> None:
    """The flat-feet hull contains the thesis polygon: its signed distance is never smaller (random points, seeded)."""
    rng = np.random.default_rng(7)
    t = rng.uniform(0.0, GAIT.duration, 4000)
    x_ref = np.array([GAIT.foot_at(LEFT, float(ti)).x + GAIT.foot_at(RIGHT, float(ti)).x for ti in t]) * 0.5
    pts = np.column_stack([x_ref + rng.uniform(-0.5, 0.5, t.size), rng.uniform(-0.3, 0.3, t.size)])
    d_thesis = signed_distances(GAIT, t, pts, "thesis")
    d_hull = signed_distances(GAIT, t, pts, "hull")
    assert np.all(d_hull >= d_thesis - 1e-12)
    assert np.any(d_hull > d_thesis + 0.01)  # and they differ (in double support)


def test_vectorised_equals_scalar() -> None:
    """signed_distances equals signed_distance point by point (seeded random points and times)."""
    rng = np.random.default_rng(3)
    t = rng.uniform(0.0, GAIT.duration, 300)
    pts = np.column_stack([rng.uniform(-0.3, 7.0, 300), rng.uniform(-0.3, 0.3, 300)])
    vec = signed_distances(GAIT, t, pts)
    scal = [signed_distance(GAIT, float(ti), p) for ti, p in zip(t, pts)]
    np.testing.assert_allclose(vec, scal, atol=1e-15)
    ref = [polygon_signed_distance(support_polygon(GAIT, float(ti)), p[None])[0] for ti, p in zip(t, pts)]
    np.testing.assert_allclose(vec, ref, atol=1e-15)


def test_bad_arguments() -> None:
    """An unknown mode or mismatched shapes raise PlanningError naming the value."""
    with pytest.raises(PlanningError, match="mode"):
        support_polygon(GAIT, 1.0, mode="square")
    with pytest.raises(PlanningError, match="shape"):
        signed_distances(GAIT, np.zeros(3), np.zeros((2, 2)))
