"""Tests of the PyBullet backend (no ROS): standing, sensors and their conventions, servos,
pushes, determinism.  About 10 s of sim time in total (a few seconds of wall time)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heeltoe_model.robot import GRAVITY, load_robot, stand_pose
from heeltoe_msgs_py.types import JointCommand, Observation
from heeltoe_sim.backend import PyBulletBackend, SimError

STAND_S = 5.0  # [s] of standing


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def standing(robot):
    """5 s of standing in the stand pose (hold command), every observation."""
    with PyBulletBackend(robot) as sim:
        obs = [sim.reset()]
        com = sim.center_of_mass()
        for _ in range(int(round(STAND_S / sim.control_period))):
            obs.append(sim.step(None))
        yield obs, com


def world_wrench(obs: Observation, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ankle point, force, torque about the ankle) in odom for a foot of yaw = roll = 0.

    The sensor reports (F, τ) in the ankle frame; rotate by the sole pitch (the ankle frame and
    the sole frame share their orientation)."""
    w = obs.wrench_l if side == "l_" else obs.wrench_r
    x, y, z, pitch = obs.sole_pose[side]
    c, s = math.cos(pitch), math.sin(pitch)
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([x, y, z]), R @ w.force, R @ w.torque


def zmp(obs: Observation) -> np.ndarray:
    """ZMP on the ground z = 0 from the two ankle wrenches (ground on foot, about the ankle a).

    Moments about a ground point p: τ_p = Σ_i [τ_i + (a_i - p) × F_i].  Setting τ_p,x = τ_p,y = 0
    with p_z = 0 and d_i = a_i - p gives
        p_x = Σ (a_x F_z - τ_y - a_z F_x) / Σ F_z,   p_y = Σ (a_y F_z + τ_x - a_z F_y) / Σ F_z,
    i.e. for one flat foot with the ankle on the sole p = a + (-τ_y / F_z, τ_x / F_z)."""
    num = np.zeros(2)
    fz = 0.0
    for side in ("l_", "r_"):
        a, f, tau = world_wrench(obs, side)
        num += np.array([a[0] * f[2] - tau[1] - a[2] * f[0], a[1] * f[2] + tau[0] - a[2] * f[1]])
        fz += f[2]
    return num / fz


def stand_com_x_closed_form(robot, height: float) -> float:
    """x of the whole-body COM in the stand pose from the leg geometry (no simulator).

    Hip, small hip/ankle links, trunk and foot COMs lie on x = 0 (η = 0.5 puts the foot's
    centre under the ankle); the thigh and shank COMs sit half-way to the knee, which is
    l_t sin(-q_hip) ahead of the hip-ankle line."""
    q = stand_pose(robot, height)
    x_knee = robot.thigh_length * math.sin(-q[2])
    m = robot.link_masses
    foot_x = 0.5 * (robot.heel_offset + robot.toe_offset)
    per_leg = (m["thigh"] + m["shank"]) * 0.5 * x_knee + m["foot"] * foot_x
    return 2.0 * per_leg / robot.total_mass


# ---- standing -------------------------------------------------------------------------------
def test_standing_trunk_drift_below_1mm(standing):
    """Standing 5 s in the stand pose, the trunk moves less than 1 mm."""
    obs, _ = standing
    drift = np.linalg.norm(obs[-1].base_position - obs[0].base_position)
    print(f"trunk drift over {STAND_S} s: {drift * 1e6:.2f} um")
    assert drift < 1e-3


def test_standing_vertical_forces_sum_to_weight(standing, robot):
    """Standing, the two ankle sensors' F_z sum to M g within 1 % at every tick."""
    obs, _ = standing
    weight = robot.total_mass * GRAVITY
    total = np.array([o.wrench_l.force[2] + o.wrench_r.force[2] for o in obs])
    print(f"ΣF_z / (M g): min {total.min() / weight:.5f} max {total.max() / weight:.5f}")
    assert np.all(np.abs(total - weight) < 0.01 * weight)


def test_standing_load_splits_evenly(standing, robot):
    """Standing symmetric, each foot carries half the weight to within 1 % of the weight."""
    obs, _ = standing
    weight = robot.total_mass * GRAVITY
    share = obs[-1].wrench_l.force[2] / weight
    print(f"left foot share {share:.4f}")
    assert abs(share - 0.5) < 0.01


def test_standing_zmp_is_com_projection(standing, robot):
    """Standing, the ZMP from the wrenches is within 5 mm of the COM's ground projection
    (closed form from the leg geometry, and the simulator's COM)."""
    obs, com = standing
    expected_x = stand_com_x_closed_form(robot, 0.55)
    for o in obs[1:]:
        z = zmp(o)
        assert abs(z[0] - expected_x) < 5e-3 and abs(z[1]) < 5e-3, (o.t, z, expected_x)
    z = zmp(obs[-1])
    mid = 0.5 * (obs[-1].sole_pose["l_"][:2] + obs[-1].sole_pose["r_"][:2])
    print(
        f"ZMP {z} m; COM closed form x = {expected_x:.5f}, simulator COM {com[:2]}; "
        f"offset from the feet midpoint {z - mid} m"
    )
    assert np.linalg.norm(z - com[:2]) < 5e-3


def test_standing_imu_reads_plus_g(standing):
    """Standing, the IMU's specific force is (0, 0, +g) within 0.05 m/s² and its rate ~0."""
    obs, _ = standing
    for o in obs[1:]:
        assert np.allclose(o.imu_linear_acceleration, [0.0, 0.0, GRAVITY], atol=0.05), o.imu_linear_acceleration
        assert np.allclose(o.imu_angular_velocity, 0.0, atol=1e-3)


def test_standing_contacts_at_sole_corners(standing, robot):
    """Standing, each foot touches the ground at its four sole corners, soles flat on z ≈ 0."""
    o = standing[0][-1]
    for side in ("l_", "r_"):
        x, y, z, pitch = o.sole_pose[side]
        assert abs(z) < 5e-4 and abs(pitch) < 1e-3
        pts = o.contact_points[side]
        assert pts.shape == (4, 3)
        rel = np.sort(np.abs(pts[:, :2] - [x, y]), axis=0)
        assert np.allclose(rel[:, 0], robot.toe_offset, atol=1e-4)
        assert np.allclose(rel[:, 1], 0.5 * robot.foot_width, atol=1e-4)


@settings(max_examples=4, deadline=None)
@given(height=st.floats(min_value=0.45, max_value=0.66))
def test_reset_puts_soles_on_ground_under_hips(height):
    """After reset, for any reachable stand height, both soles lie on z = 0 under the hips
    (y = ±hip_width / 2, x = 0) and base_link is at that height, to 0.5 mm."""
    robot = load_robot()
    with PyBulletBackend(robot, stand_height=height) as sim:
        o = sim.reset()
    for side, sign in (("l_", 1.0), ("r_", -1.0)):
        x, y, z, _ = o.sole_pose[side]
        assert abs(z) < 5e-4 and abs(x) < 5e-4 and abs(y - sign * 0.5 * robot.hip_width) < 5e-4
    assert abs(o.base_position[2] - height) < 5e-4


# ---- sensor conventions ------------------------------------------------------------------
def test_friction_balances_a_steady_push(robot):
    """A steady horizontal push P on the trunk is balanced by the ground: Σ F_xy = -P (1 N)."""
    push = np.array([40.0, -30.0, 0.0])
    with PyBulletBackend(robot) as sim:
        sim.reset()
        sim.push(push, duration=1.5)
        for _ in range(int(1.0 / sim.control_period)):
            o = sim.step(None)
        total = world_wrench(o, "l_")[1] + world_wrench(o, "r_")[1]
    print(f"push {push[:2]} N, ground friction {total[:2]} N")
    assert np.allclose(total[:2], -push[:2], atol=1.0)
    assert np.linalg.norm(o.base_linear_velocity) < 1e-3


# ---- joint servos -----------------------------------------------------------------------
def test_joint_step_settles_in_the_air(robot):
    """With the base fixed, a 0.3 rad step on every pitch joint settles to < 1e-3 rad in 0.3 s."""
    with PyBulletBackend(robot, fixed_base=True) as sim:
        o = sim.reset()
        target = o.q.copy()
        step = np.zeros(12)
        for i in (2, 3, 4, 8, 9, 10):
            step[i] = 0.3 if i in (3, 9) else -0.3
        target += step
        err_hist = []
        for _ in range(int(0.3 / sim.control_period)):
            o = sim.step(JointCommand(target, np.zeros(12)))
            err_hist.append(np.max(np.abs(o.q - target)))
    err = np.array(err_hist)
    rise = np.argmax(err < 0.1 * 0.3) * sim.control_period
    print(f"step 0.3 rad: 90 % rise {rise * 1e3:.0f} ms, final max error {err[-1]:.2e} rad")
    assert err[-1] < 1e-3


def test_loaded_squat_step_tracks(robot):
    """Standing, a step of the stand pose from 0.55 m to 0.52 m settles: trunk at 0.52 m
    within 2 mm and every joint within 5e-3 rad after 1 s."""
    with PyBulletBackend(robot) as sim:
        o = sim.reset()
        target = stand_pose(robot, 0.52)
        for _ in range(int(1.0 / sim.control_period)):
            o = sim.step(JointCommand(target, np.zeros(12)))
    err = np.abs(o.q - target)
    print(f"loaded squat: trunk z {o.base_position[2]:.5f} m, max joint error {err.max():.2e} rad, τ {np.round(o.tau, 1)}")
    assert abs(o.base_position[2] - 0.52) < 2e-3
    assert err.max() < 5e-3


def test_feedforward_sine_tracking_error_is_small(robot):
    """With the base fixed, a 1 Hz, 0.2 rad sine on the knees (positions + velocities), each
    command being the reference at the END of its control period, is tracked within 5e-3 rad
    (max over the last half second)."""
    with PyBulletBackend(robot, fixed_base=True) as sim:
        o = sim.reset()
        q0 = o.q.copy()
        errs = []
        w = 2.0 * math.pi
        for _k in range(int(1.0 / sim.control_period)):
            t = o.t + sim.control_period  # the command is the state at the end of the period
            q = q0.copy()
            dq = np.zeros(12)
            q[[3, 9]] += 0.2 * math.sin(w * t)
            dq[[3, 9]] = 0.2 * w * math.cos(w * t)
            o = sim.step(JointCommand(q, dq))
            t1 = o.t
            ref = q0[[3, 9]] + 0.2 * math.sin(w * t1)
            errs.append(np.max(np.abs(o.q[[3, 9]] - ref)))
    e = np.array(errs[len(errs) // 2 :])
    print(f"sine tracking: max error {e.max():.2e} rad, rms {np.sqrt(np.mean(e**2)):.2e} rad")
    assert e.max() < 5e-3


# ---- pushes ---------------------------------------------------------------------------------
@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (0.0, -1.0, 0.0)])
def test_push_moves_trunk_in_push_direction(robot, direction):
    """A 0.1 s push of 300 N (its moment about the support edge exceeds the weight's) moves
    the trunk along the push, more than across it."""
    u = np.array(direction)
    with PyBulletBackend(robot) as sim:
        o0 = sim.reset()
        sim.push(300.0 * u)
        for _ in range(int(0.15 / sim.control_period)):
            o = sim.step(None)
    d = o.base_position - o0.base_position
    along = float(d @ u)
    across = float(np.linalg.norm(d[:2] - along * u[:2]))
    print(f"push {u}: moved {d} m")
    assert along > 1e-3 and along > 3.0 * across


# ---- determinism and isolation ---------------------------------------------------------
def _run(robot, n: int, sim: PyBulletBackend | None = None) -> list[Observation]:
    own = sim is None
    sim = sim or PyBulletBackend(robot)
    try:
        out = [sim.reset()]
        q0 = out[0].q.copy()
        for k in range(n):
            if k == 20:
                sim.push([60.0, 20.0, 0.0], duration=0.05)
            s = math.sin(0.05 * k)
            q = q0.copy()
            q[[3, 9]] += 0.1 * s
            dq = np.zeros(12)
            dq[[3, 9]] = 0.1 * 0.05 / sim.control_period * math.cos(0.05 * k)
            out.append(sim.step(JointCommand(q, dq) if k % 7 else None))
        return out
    finally:
        if own:
            sim.close()


def _same(a: Observation, b: Observation) -> bool:
    arrays = lambda o: [  # noqa: E731
        o.q, o.dq, o.tau, o.wrench_l.force, o.wrench_l.torque, o.wrench_r.force, o.wrench_r.torque,
        o.imu_orientation, o.imu_angular_velocity, o.imu_linear_acceleration, o.base_position,
        o.base_orientation, o.base_linear_velocity, o.base_angular_velocity,
        *o.contact_points.values(), *o.sole_pose.values(),
    ]
    return a.t == b.t and all(np.array_equal(x, y) for x, y in zip(arrays(a), arrays(b), strict=True))


def test_two_runs_are_bit_identical(robot):
    """Two backends in one process given the same commands and pushes produce bit-identical
    observations (stepped interleaved, so they cannot share hidden state)."""
    a, b = PyBulletBackend(robot), PyBulletBackend(robot)
    try:
        assert a.client_id != b.client_id
        ra, rb = [a.reset()], [b.reset()]
        q0 = ra[0].q.copy()
        for k in range(200):
            q = q0.copy()
            q[[3, 9]] += 0.1 * math.sin(0.05 * k)
            if k == 20:
                a.push([60.0, 20.0, 0.0], duration=0.05)
                b.push([60.0, 20.0, 0.0], duration=0.05)
            cmd = JointCommand(q, np.zeros(12))
            ra.append(a.step(cmd))
            rb.append(b.step(cmd))
    finally:
        a.close()
        b.close()
    assert all(_same(x, y) for x, y in zip(ra, rb, strict=True))
    assert not np.array_equal(ra[0].q, ra[-1].q)  # it did move


def test_reset_restores_the_initial_run(robot):
    """After a reset, the same commands reproduce the first run bit for bit."""
    with PyBulletBackend(robot) as sim:
        first = _run(robot, 60, sim)
        second = _run(robot, 60, sim)
    assert all(_same(x, y) for x, y in zip(first, second, strict=True))


# ---- bad input ----------------------------------------------------------------------------
def test_nan_command_is_refused(robot):
    """A command with a NaN, or of the wrong length, raises SimError and is not applied."""
    with PyBulletBackend(robot) as sim:
        sim.reset()
        held = sim.held_command
        bad = held.position.copy()
        bad[4] = float("nan")
        with pytest.raises(SimError, match="non-finite"):
            sim.step(JointCommand(bad, np.zeros(12)))
        with pytest.raises(SimError, match="shape"):
            sim.step(JointCommand(held.position[:11], np.zeros(11)))
        assert np.array_equal(sim.held_command.position, held.position)


def test_non_integer_rate_ratio_is_refused(robot):
    """physics_rate_hz / control_rate_hz must be an integer: 1000 / 300 is refused by name."""
    with pytest.raises(SimError, match="physics_rate_hz / control_rate_hz"):
        PyBulletBackend(robot, physics_rate_hz=1000.0, control_rate_hz=300.0)


def test_unreachable_stand_height_is_refused(robot):
    """A stand height beyond the leg length is refused with SimError naming it."""
    with pytest.raises(SimError, match="stand_height"):
        PyBulletBackend(robot, stand_height=0.9)


# ---- rendering ----------------------------------------------------------------------------
def test_render_is_an_rgb_image_of_the_robot(robot):
    """render() gives an (H, W, 3) uint8 image whose centre column differs from a robot-less
    corner column (the robot is in view)."""
    with PyBulletBackend(robot) as sim:
        sim.reset()
        img = sim.render(160, 120)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    centre = img[20:80, 78:82].astype(float)
    edge = img[20:80, 2:6].astype(float)
    assert np.abs(centre - edge).mean() > 10.0


def test_rendered_run_writes_an_animated_gif(robot, tmp_path):
    """Frames rendered while the robot is pushed over write a looping GIF with one frame per
    render at the requested frame rate."""
    from PIL import Image

    from heeltoe_sim.camera import write_gif

    frames = []
    with PyBulletBackend(robot) as sim:
        sim.reset()
        sim.push([400.0, 0.0, 0.0], duration=0.2)
        for k in range(60):
            sim.step(None)
            if k % 20 == 0:
                frames.append(sim.render(80, 60))
    out = write_gif(frames, tmp_path / "run.gif", fps=10.0)
    with Image.open(out) as im:
        assert im.n_frames == len(frames) == 3
        im.seek(1)
        assert im.info["duration"] == 100
