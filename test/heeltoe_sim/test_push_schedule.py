"""When a /heeltoe_sim/push is applied (:mod:`heeltoe_sim.push_schedule`), in process: scheduled
for its tick, at once when stamped zero/past or wall-clock-like, late ones counted, base_link
forces rotated by the trunk orientation, frames checked."""

from __future__ import annotations

import math

import numpy as np

from heeltoe_sim.push_schedule import MAX_PUSH_LEAD, PushSchedule, frame_error

NS = 5_000_000
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def test_pushes_wait_for_their_tick_in_order_of_arrival() -> None:
    ps = PushSchedule()
    f = np.array([10.0, 0.0, 0.0])
    assert ps.add(4 * NS, f, "odom", NS) is None
    assert ps.add(0, 2 * f, "", NS) is None  # stamp zero: the next tick
    assert [p[0] for p in ps.take_due(NS)] == [0] and len(ps.pending) == 1
    assert ps.take_due(3 * NS) == []
    due = ps.take_due(4 * NS)  # exactly on its tick
    assert len(due) == 1 and ps.pending == []
    forces = ps.forces(due, 3 * NS, IDENTITY, 0.02, lambda m: None)
    assert np.array_equal(forces[0], f) and ps.applied == 1 and ps.late == 0


def test_a_wall_clock_stamp_is_applied_now_and_a_late_push_is_counted() -> None:
    ps = PushSchedule()
    warning = ps.add(int((MAX_PUSH_LEAD + 10.0) * 1e9), np.ones(3), "odom", NS)
    assert warning is not None and "a wall-clock stamp?" in warning and ps.pending[0][0] == 0
    ps.pending = []
    ps.add(2 * NS, np.ones(3), "odom", 5 * NS)  # its tick was stepped already
    warned: list[str] = []
    ps.forces(ps.take_due(5 * NS), 4 * NS, IDENTITY, 0.025, warned.append)
    assert ps.late == 1 and warned == ["/heeltoe_sim/push for t = 0.010 s arrived late: applied at t = 0.025 s"]


def test_a_base_link_force_is_rotated_into_odom() -> None:
    ps = PushSchedule()
    yaw90 = np.array([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
    (force,) = ps.forces([(0, np.array([10.0, 0.0, 0.0]), "base_link")], -1, yaw90, 0.0, lambda m: None)
    assert np.allclose(force, [0.0, 10.0, 0.0])


def test_frames() -> None:
    assert frame_error("") is None and frame_error("odom") is None and frame_error("base_link") is None
    assert frame_error("map") == "push frame_id 'map' must be 'odom', 'base_link' or empty"
