"""Tests of heeltoe_model.polygon: the convex hull and the signed distance to a convex polygon."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_model.polygon import convex_hull, polygon_signed_distance

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def test_signed_distance_unit_square() -> None:
    """Signed distance to the unit square: +0.5 at the centre, +0.1 near an edge, 0 on it, -1 / -√2 outside."""
    pts = np.array([[0.5, 0.5], [0.1, 0.5], [1.0, 0.3], [2.0, 0.5], [2.0, 2.0], [-0.5, -0.5], [0.5, -0.25]])
    want = [0.5, 0.1, 0.0, -1.0, -math.sqrt(2.0), -math.sqrt(0.5), -0.25]
    np.testing.assert_allclose(polygon_signed_distance(SQUARE, pts), want, atol=1e-15)


def test_signed_distance_triangle() -> None:
    """Right triangle (0,0), (2,0), (0,2): inside distance to the hypotenuse is (2 - x - y)/√2, outside the corner distance."""
    tri = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    pts = np.array([[0.9, 0.9], [0.2, 0.3], [3.0, -1.0], [2.0, 2.0]])
    want = [0.2 / math.sqrt(2.0), 0.2, -math.sqrt(2.0), -math.sqrt(2.0)]
    np.testing.assert_allclose(polygon_signed_distance(tri, pts), want, atol=1e-15)


def test_signed_distance_degenerate() -> None:
    """A segment or point polygon has no inside: the signed distance is minus the Euclidean distance."""
    seg = np.array([[0.0, 0.0], [1.0, 0.0]])
    np.testing.assert_allclose(polygon_signed_distance(seg, np.array([[0.5, 0.0], [0.5, 2.0], [3.0, 0.0]])), [0.0, -2.0, -2.0])
    np.testing.assert_allclose(polygon_signed_distance(seg[:1], np.array([[3.0, 4.0]])), [-5.0])


def test_convex_hull_ccw_drops_interior_and_collinear() -> None:
    """convex_hull returns the CCW corners only (interior and collinear points dropped)."""
    pts = np.vstack([SQUARE, [[0.5, 0.5], [0.5, 0.0], [1.0, 0.5]]])
    hull = convex_hull(pts)
    assert len(hull) == 4
    area = 0.5 * np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    assert area == pytest.approx(1.0)
