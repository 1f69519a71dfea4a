"""The IK command of tick step 5 (heeltoe_controller.leg_command) against its closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from heeltoe_controller.controller import PreviewController
from heeltoe_controller.reference import synthetic_walk
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot
from heeltoe_msgs_py.contract import SIDES


@pytest.fixture(scope="module")
def ctrl():
    robot = load_robot()
    return PreviewController(robot, synthetic_walk(robot, kinematics=RobotKinematics(robot)))


def test_no_correction_commands_the_plan(ctrl) -> None:
    """δ = 0, aids off: the legs' IK of the planned sole poses gives the plan's joints and rates."""
    g, legs, dt = ctrl.grid, ctrl.legs, ctrl.config.dt
    legs.reset()
    k1 = g.n_plan // 2
    cmd, trunk = legs.command(g, k1, np.zeros(2), np.zeros(2), None, dt, ctrl.stats)
    np.testing.assert_allclose(cmd.position, g.q[k1], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(cmd.velocity, g.dq[k1], rtol=0.0, atol=1e-9 / dt)
    np.testing.assert_array_equal(trunk.position, g.trunk_pos[k1])
    np.testing.assert_array_equal(trunk.velocity, g.trunk_vel[k1])


def test_correction_moves_the_soles_by_minus_rt_delta(ctrl) -> None:
    """p_sole^base = leg_fk(q_plan)_p - R_tᵀ (δx, δy, 0), orientation unchanged; the joint rates
    are the plan's plus (Δq[k+1] - Δq[k]) / Δt; the trunk command is trunk[k+1] + (δ, 0)."""
    g, legs, dt = ctrl.grid, ctrl.legs, ctrl.config.dt
    legs.reset()
    k1 = g.n_plan // 3
    delta, delta_vel = np.array([0.01, -0.004]), np.array([0.02, 0.01])
    cmd, trunk = legs.command(g, k1, delta, delta_vel, None, dt, ctrl.stats)
    shift = g.trunk_R[k1].T @ np.array([delta[0], delta[1], 0.0])
    geometry = ctrl.kinematics.geometry
    for i, side in enumerate(SIDES):
        R, p = geometry.fk(side, cmd.position[6 * i : 6 * i + 6])
        np.testing.assert_allclose(p, g.sole_p_in_base[k1, i] - shift, rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(R, g.sole_R_in_base[k1, i], rtol=0.0, atol=1e-9)
    dq_corr = cmd.position - g.q[k1]
    np.testing.assert_allclose(cmd.velocity, g.dq[k1] + dq_corr / dt, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(trunk.position[:2], g.trunk_pos[k1, :2] + delta, rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(trunk.velocity[:2], g.trunk_vel[k1, :2] + delta_vel, rtol=0.0, atol=1e-15)
    np.testing.assert_array_equal(trunk.correction, delta)
    again, _ = legs.command(g, k1, delta, delta_vel, None, dt, ctrl.stats)  # the same correction again: rate = plan's
    np.testing.assert_allclose(again.velocity, g.dq[k1], rtol=0.0, atol=1e-9)
