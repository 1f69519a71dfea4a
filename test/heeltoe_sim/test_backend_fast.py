"""The backend's fast physics step (``StepOptions.fast_step``: both feet's F/T sums in plain floats, one
link-state and one contact query per physics step, the servo references of a tick at once) is
bit-identical to the reference path it replaces: every field of every observation equal."""

from __future__ import annotations

import numpy as np

import heeltoe_sim.backend as backend
from heeltoe_model.robot import load_robot
from heeltoe_msgs_py.types import JointCommand, Observation

ARRAYS = (
    "q", "dq", "tau", "imu_orientation", "imu_angular_velocity", "imu_linear_acceleration",
    "base_position", "base_orientation", "base_linear_velocity", "base_angular_velocity",
)


def _episode(fast: bool, fixed_base: bool, ticks: int) -> list[Observation]:
    """A standing robot (or one bolted in the air) driven by a moving command (a squat sine
    with its feed-forward velocity), pushed at tick 30, stepped ``ticks`` times."""
    out = []
    options = backend.StepOptions(fast_step=fast)
    with backend.PyBulletBackend(load_robot(), fixed_base=fixed_base, step_options=options) as sim:
        out.append(sim.reset())
        hold = sim.stand_command().position
        shape = np.array([0.0, 0.0, 1.0, -2.0, 1.0, 0.0] * 2)
        for k in range(ticks):
            if k == 30:
                sim.push([60.0, 30.0, 0.0])
            a = 0.05 * k
            cmd = JointCommand(hold + 0.03 * np.sin(a) * shape, 0.03 * 0.05 * 200.0 * np.cos(a) * shape)
            out.append(sim.step(cmd if k >= 10 else None))
    return out


def _assert_identical(a: list[Observation], b: list[Observation]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.t == y.t
        for name in ARRAYS:
            assert np.array_equal(getattr(x, name), getattr(y, name)), (x.t, name)
        for w in ("wrench_l", "wrench_r"):
            assert np.array_equal(getattr(x, w).force, getattr(y, w).force), (x.t, w)
            assert np.array_equal(getattr(x, w).torque, getattr(y, w).torque), (x.t, w)
        for side in ("l_", "r_"):
            assert np.array_equal(x.contact_points[side], y.contact_points[side]), (x.t, side)
            assert np.array_equal(x.sole_pose[side], y.sole_pose[side]), (x.t, side)


def test_fast_step_is_bit_identical_standing_moving_and_pushed() -> None:
    ref = _episode(False, False, 120)
    fast = _episode(True, False, 120)
    # the command's jump at tick 10 makes the robot hop: flat, airborne and edge contacts all occur
    assert {0, 2, 4} <= {len(o.contact_points["l_"]) for o in fast}
    _assert_identical(ref, fast)


def test_fast_step_is_bit_identical_without_contacts() -> None:
    ref = _episode(False, True, 40)
    fast = _episode(True, True, 40)
    assert all(len(o.contact_points["l_"]) == 0 for o in fast)
    _assert_identical(ref, fast)
