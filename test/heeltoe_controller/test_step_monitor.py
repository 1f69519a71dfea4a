"""Step monitor (issue #15, heeltoe_controller.step_adjust) against the LIPM's closed forms:
Δξ = Δc + Δċ/ω, Δξ(τ) = Δξ e^{ωτ} with the CoP on the plan, and the un-pushed plan never asks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_controller import step_adjust as sa
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.polygon import convex_hull
from heeltoe_model.robot import GRAVITY, load_robot
from heeltoe_model.walk_params import WalkParams
from heeltoe_planner.plan import make_plan

DT = 0.005


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def grid(robot):
    kin = RobotKinematics(robot)
    plan = make_plan(WalkParams(n_steps=4), robot, kinematics=kin)
    return ReferenceTrajectory.from_plan(plan, robot, kin).grid(DT)


def _k(t: float) -> int:
    return int(round(t / DT))


def test_config_is_validated():
    assert sa.StepAdjustConfig().enabled is True
    with pytest.raises(sa.StepAdjustError, match="step_adjustment = 1 must be a bool"):
        sa.StepAdjustConfig(enabled=1)  # type: ignore[arg-type]
    with pytest.raises(sa.StepAdjustError, match=r"step_adjustment_max = 0.6 m must be in \[0.0, 0.5\] m"):
        sa.StepAdjustConfig(max_adjustment=0.6)
    with pytest.raises(sa.StepAdjustError, match="step_adjustment_max = nan"):
        sa.StepAdjustConfig(max_adjustment=float("nan"))
    with pytest.raises(sa.StepAdjustError, match="margin"):
        sa.StepAdjustConfig(margin=-0.01)


def test_requested_displacement_is_the_lipm_deviation_clipped():
    w, tau = 4.0, 0.3
    d = sa.requested_displacement(np.array([0.01, -0.02]), w, tau, 0.2)
    assert np.allclose(d, np.array([0.01, -0.02]) * math.exp(w * tau))
    d = sa.requested_displacement(np.array([0.1, -0.1]), w, tau, 0.2)
    assert np.allclose(d, [0.2, -0.2])
    assert np.allclose(sa.requested_displacement(np.array([0.05, 0.0]), w, -1.0, 0.2), [0.05, 0.0])  # τ < 0: now


def test_absorbed_by_the_ankle_or_by_the_next_footstep():
    stance = convex_hull(np.array([[0.0, 0.0], [0.2, 0.0], [0.2, 0.1], [0.0, 0.1]]))
    region = convex_hull(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.3], [0.0, 0.3]]))
    zmp, xi_td, w = np.array([0.1, 0.05]), np.array([0.5, 0.15]), 4.0
    # ankle: p_ref + Δξ inside the stance sole (even if the prediction leaves the region)
    assert sa.deviation_absorbed(np.array([0.09, 0.0]), zmp, stance, np.array([5.0, 5.0]), region, w, 1.0)
    # next footstep: ξ_ref_td + Δξ e^{ωτ} = 0.5 + 0.11 e^{0.4} = 0.664 < 1
    tau = 0.1
    assert sa.deviation_absorbed(np.array([0.11, 0.0]), zmp, stance, xi_td, region, w, tau)
    # neither: 0.5 + 0.11 e^{ωτ} > 1 for τ > ln(0.5/0.11)/ω
    tau_c = math.log(0.5 / 0.11) / w
    assert not sa.deviation_absorbed(np.array([0.11, 0.0]), zmp, stance, xi_td, region, w, tau_c + 0.01)
    assert sa.deviation_absorbed(np.array([0.11, 0.0]), zmp, stance, xi_td, region, w, tau_c - 0.01)
    # margin: the same point 2 cm inside is not enough for margin 0.03
    assert not sa.deviation_absorbed(np.array([0.11, 0.0]), zmp, stance, xi_td, region, w,
                                     math.log(0.48 / 0.11) / w, margin=0.03)


def test_the_unpushed_plan_never_asks(robot, grid):
    mon = sa.StepMonitor(robot)
    for k in range(grid.n_plan - 1):
        assert mon.update(grid, k, float(grid.t[k]), grid.trunk_pos[k], grid.trunk_vel[k]) is None
    assert mon.requests == 0


def test_a_push_at_mid_single_support_asks_for_the_lipm_displacement(robot, grid):
    """Step 2 of the table 7.1 walk: SS_2 = [1.7, 2.6) s (left swing), touchdown at DS_2 = 2.6 s;
    a +0.6 m/s trunk velocity at 2.15 s: Δξ = 0.6/ω, d = Δξ e^{ωτ} (max_adjustment 0.5 m): the
    sole (0.224 m long) can't hold 0.14 m, the next footstep region can't hold Δξ e^{ωτ}."""
    k = _k(2.15)
    assert grid.contact[k].tolist() == [False, True]
    mon = sa.StepMonitor(robot, sa.StepAdjustConfig(max_adjustment=0.5))
    w = math.sqrt(GRAVITY / grid.trunk_pos[k, 2])
    dv = np.array([0.6, 0.0, 0.0])
    req = mon.update(grid, k, float(grid.t[k]), grid.trunk_pos[k], grid.trunk_vel[k] + dv)
    assert req is not None and mon.requests == 1 and mon.last is req
    td = int(np.flatnonzero(grid.contact[k:, 0])[0]) + k
    assert req.touchdown_time == pytest.approx(grid.t[td]) and req.touchdown_time == pytest.approx(2.6, abs=0.1)
    tau = (td - k) * DT
    assert np.allclose(req.xi_error, [0.6 / w, 0.0], atol=1e-12)
    assert np.allclose(req.displacement, [min(0.5, 0.6 / w * math.exp(w * tau)), 0.0], atol=1e-12)
    # the same state at the next tick: no second request for this swing (it did not grow)
    assert mon.update(grid, k + 1, float(grid.t[k + 1]), grid.trunk_pos[k + 1], grid.trunk_vel[k + 1] + dv) is None
    # a larger deviation in the same swing replaces it
    dv2 = dv + np.array([0.0, 0.3, 0.0])
    req2 = mon.update(grid, k + 2, float(grid.t[k + 2]), grid.trunk_pos[k + 2], grid.trunk_vel[k + 2] + dv2)
    assert req2 is not None and req2.displacement[1] > req.displacement[1] + sa.REQUEST_GROWTH
    assert mon.requests == 2
    # clipped at max_adjustment
    mon2 = sa.StepMonitor(robot, sa.StepAdjustConfig(max_adjustment=0.1))
    req3 = mon2.update(grid, k, float(grid.t[k]), grid.trunk_pos[k], grid.trunk_vel[k] + dv)
    assert req3 is not None and req3.displacement[0] == pytest.approx(0.1)
    # reset forgets what was sent
    mon.reset()
    assert mon.update(grid, k, float(grid.t[k]), grid.trunk_pos[k], grid.trunk_vel[k] + dv) is not None


def test_off_double_support_and_bad_states_never_ask(robot, grid):
    k = _k(2.15)
    dv = np.array([0.5, 0.0, 0.0])
    off = sa.StepMonitor(robot, sa.StepAdjustConfig(enabled=False))
    assert off.update(grid, k, float(grid.t[k]), grid.trunk_pos[k], grid.trunk_vel[k] + dv) is None
    mon = sa.StepMonitor(robot)
    kd = _k(2.65)  # DS_2: both feet down
    assert grid.contact[kd].all()
    assert mon.update(grid, kd, float(grid.t[kd]), grid.trunk_pos[kd], grid.trunk_vel[kd] + dv) is None
    assert mon.update(grid, k, float(grid.t[k]), grid.trunk_pos[k], np.array([np.nan, 0.0, 0.0])) is None
    assert mon.update(grid, grid.size + 5, 0.0, grid.trunk_pos[k], grid.trunk_vel[k] + dv) is None
    assert mon.requests == 0


def test_small_pushes_are_left_to_the_ankle(robot, grid):
    """0.05 m/s (4 N s on 80 kg) at mid single support: p_ref + Δξ stays in the stance sole."""
    k = _k(2.15)
    mon = sa.StepMonitor(robot)
    assert mon.update(grid, k, float(grid.t[k]), grid.trunk_pos[k], grid.trunk_vel[k] + np.array([0.05, 0.0, 0.0])) is None
