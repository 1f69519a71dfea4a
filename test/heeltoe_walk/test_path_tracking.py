"""heeltoe_walk.path_tracking: pose error, circle fit, commanded paths (closed forms)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_walk.path_tracking import fit_circle, goal_path, integrate_cmd_vel, pose_error, swept_yaw, wrap


def test_pose_error_wraps_the_heading() -> None:
    e_p, e_psi = pose_error((1.0, 2.0, math.pi - 0.01), (1.03, 2.04, -math.pi + 0.01))
    assert e_p == pytest.approx(0.05)
    assert e_psi == pytest.approx(0.02)


def test_pose_error_refuses_nan() -> None:
    with pytest.raises(ValueError, match="final pose"):
        pose_error((float("nan"), 0.0, 0.0), (0.0, 0.0, 0.0))


def test_fit_circle_exact_and_noisy() -> None:
    th = np.linspace(0.0, 2.0 * math.pi, 200)
    xy = np.column_stack([0.3 + 1.2 * np.cos(th), -0.5 + 1.2 * np.sin(th)])
    cx, cy, r, rms = fit_circle(xy)
    assert (cx, cy, r) == pytest.approx((0.3, -0.5, 1.2), abs=1e-9)
    assert rms < 1e-9
    rng = np.random.default_rng(0)
    wobble = 0.03 * np.sin(8 * th)  # the trunk's sway about the circle
    xy2 = np.column_stack([(1.0 + wobble) * np.cos(th), (1.0 + wobble) * np.sin(th)]) + rng.normal(0, 0.002, (200, 2))
    _, _, r2, rms2 = fit_circle(xy2)
    assert abs(r2 - 1.0) < 0.005 and 0.015 < rms2 < 0.03


def test_fit_circle_refuses_collinear_and_short() -> None:
    with pytest.raises(ValueError):
        fit_circle([[0.0, 0.0], [1.0, 0.0]])
    with pytest.raises(ValueError, match="no circle"):
        fit_circle([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])


def test_integrate_cmd_vel_circle_and_side_step() -> None:
    # v = 0.25 m/s, ω = 0.25 rad/s for 2π/ω s: a full circle of radius 1 m back to the start
    t_c = 2.0 * math.pi / 0.25
    p = integrate_cmd_vel([(1.0, 0.25, 0.0, 0.25), (1.0 + t_c, 0.0, 0.0, 0.0)], t_end=t_c + 3.0)
    assert p[-1, 1:3] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert wrap(p[-1, 3]) == pytest.approx(0.0, abs=1e-9)
    mid = p[np.argmin(np.abs(p[:, 0] - (1.0 + 0.5 * t_c)))]
    assert mid[1:3] == pytest.approx([0.0, 2.0], abs=0.02)  # the far side of the circle
    _, _, r, _ = fit_circle(p[(p[:, 0] > 1.0) & (p[:, 0] < 1.0 + t_c), 1:3])
    assert r == pytest.approx(1.0, abs=1e-6)
    assert swept_yaw(p[:, 3]) == pytest.approx(2.0 * math.pi)
    # side step: v_y 0.1 m/s for 5 s from a pose facing +y: moves along -x
    q = integrate_cmd_vel([(0.0, 0.0, 0.1, 0.0), (5.0, 0.0, 0.0, 0.0)], t_end=8.0, start=(0.0, 0.0, math.pi / 2))
    assert q[-1, 1:] == pytest.approx([-0.5, 0.0, math.pi / 2], abs=1e-9)


def test_integrate_cmd_vel_refuses_bad_input() -> None:
    with pytest.raises(ValueError):
        integrate_cmd_vel([(0.0, float("inf"), 0.0, 0.0)], t_end=1.0)
    with pytest.raises(ValueError):
        integrate_cmd_vel([], t_end=1.0, dt=0.0)


def test_goal_path() -> None:
    g = goal_path((0.0, 0.0, 0.0), [(2.0, 0.0, 0.0), (2.0, 2.0, math.pi / 2)])
    assert g.shape == (3, 3) and g[-1].tolist() == [2.0, 2.0, math.pi / 2]
