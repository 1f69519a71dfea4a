"""Sensor models and model mismatch of the sim (issue #16), ROS-free: ideal is the identity,
noise is seeded and repeatable, levels and delays are what the parameters say, bad values are
refused naming the parameter, mismatch changes the simulated robot only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_model.robot import load_robot
from heeltoe_sim.backend import PyBulletBackend
from heeltoe_sim.realism import NOMINAL, ModelMismatch, RealismError, SensorModel, SensorPipeline, true_robot

T = 0.005


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def stream(robot):
    """1 s of standing observations (exact sensors)."""
    with PyBulletBackend(robot) as sim:
        obs = [sim.reset()]
        for _ in range(200):
            obs.append(sim.step(None))
    return obs


def run(model: SensorModel, stream):
    pipe = SensorPipeline(model, T)
    out = [pipe.reset(stream[0])]
    out += [pipe.apply(o) for o in stream[1:]]
    return out


def test_ideal_is_the_identity(stream):
    out = run(SensorModel(), stream)
    assert all(a is b for a, b in zip(out, stream))


def test_noise_is_seeded_and_repeats_after_reset(stream):
    m = SensorModel.nominal(seed=7)
    a, b = run(m, stream), run(m, stream)
    c = run(SensorModel.nominal(seed=8), stream)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.wrench_l.force, y.wrench_l.force)
        np.testing.assert_array_equal(x.imu_angular_velocity, y.imu_angular_velocity)
    assert not np.array_equal(a[5].wrench_l.force, c[5].wrench_l.force)


def test_ground_truth_is_untouched(stream):
    out = run(SensorModel.nominal(scale=3.0, delay_ticks=2), stream)
    for x, y in zip(out, stream):
        np.testing.assert_array_equal(x.base_position, y.base_position)
        np.testing.assert_array_equal(x.base_orientation, y.base_orientation)
        assert x.t == y.t


def test_noise_levels_match_the_model(stream):
    """White F/T noise std and the IMU's discrete gyro std σ_c/√T, within 15 % over 200 samples;
    the bias is constant over the episode."""
    m = SensorModel(ft_force_noise=1.0, imu_gyro_noise_density=1e-3, seed=3)
    out = run(m, stream)
    df = np.array([o.wrench_l.force - s.wrench_l.force for o, s in zip(out, stream)])
    assert np.std(df[:, 2]) == pytest.approx(1.0, rel=0.15)
    dg = np.array([o.imu_angular_velocity - s.imu_angular_velocity for o, s in zip(out, stream)])
    assert np.std(dg[:, 0]) == pytest.approx(1e-3 / math.sqrt(T), rel=0.15)
    mb = SensorModel(ft_force_bias=5.0, seed=3)
    outb = run(mb, stream)
    db = np.array([o.wrench_r.force - s.wrench_r.force for o, s in zip(outb, stream)])
    np.testing.assert_allclose(db, np.broadcast_to(db[0], db.shape), atol=1e-9)
    assert np.any(np.abs(db[0]) > 0.1)


def test_encoder_quantises_positions(stream):
    r = NOMINAL["encoder_resolution"]
    out = run(SensorModel(encoder_resolution=r), stream)
    for o, s in zip(out, stream):
        np.testing.assert_allclose(o.q / r, np.round(o.q / r), atol=1e-6)
        assert np.max(np.abs(o.q - s.q)) <= 0.5 * r + 1e-12


def test_delay_is_whole_ticks(stream):
    out = run(SensorModel(delay_ticks=2, encoder_resolution=1e-9), stream)
    np.testing.assert_allclose(out[1].wrench_l.force, stream[0].wrench_l.force)
    for k in range(2, len(stream)):
        np.testing.assert_allclose(out[k].wrench_l.force, stream[k - 2].wrench_l.force)
        np.testing.assert_allclose(out[k].q, stream[k - 2].q, atol=1e-9)
        assert out[k].t == stream[k].t


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"ft_force_noise": -1.0}, "ft_force_noise"),
        ({"imu_gyro_bias": float("nan")}, "imu_gyro_bias"),
        ({"delay_ticks": -1}, "sensor_delay_ticks"),
        ({"delay_ticks": 1.5}, "sensor_delay_ticks"),
        ({"seed": -3}, "sensor_seed"),
    ],
)
def test_bad_sensor_values_are_refused_naming_the_parameter(kwargs, name):
    with pytest.raises(RealismError, match=name):
        SensorModel(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"trunk_mass_scale": 0.0}, "trunk_mass_scale"),
        ({"link_mass_scale": -1.0}, "link_mass_scale"),
        ({"trunk_com_shift": (0.5, 0.0, 0.0)}, "trunk_com_shift_x"),
        ({"ground_friction": 0.0}, "ground_friction"),
        ({"contact_stiffness": -5.0}, "contact_stiffness"),
    ],
)
def test_bad_mismatch_values_are_refused_naming_the_parameter(kwargs, name):
    with pytest.raises(RealismError, match=name):
        ModelMismatch(**kwargs)


def test_true_robot_scales_masses_and_shifts_the_com(robot):
    assert true_robot(robot, ModelMismatch()) is robot
    r = true_robot(robot, ModelMismatch(trunk_mass_scale=1.1, trunk_com_shift=(0.02, 0.0, 0.0), ground_friction=0.5))
    assert r.trunk_mass == pytest.approx(1.1 * robot.trunk_mass)
    assert r.leg_mass == robot.leg_mass
    assert r.trunk_com_offset[0] == pytest.approx(robot.trunk_com_offset[0] + 0.02)
    assert r.foot_lateral_friction == 0.5
    r2 = true_robot(robot, ModelMismatch(link_mass_scale=0.9))
    assert r2.leg_mass == pytest.approx(0.9 * robot.leg_mass)
    assert r2.trunk_mass == pytest.approx(robot.trunk_mass)


def test_heavier_trunk_loads_the_feet_more(robot):
    """The sim's robot is the mismatched one: standing, the feet carry the scaled weight."""
    r = true_robot(robot, ModelMismatch(trunk_mass_scale=1.1))
    with PyBulletBackend(r) as sim:
        sim.reset()
        for _ in range(100):
            o = sim.step(None)
    fz = o.wrench_l.force[2] + o.wrench_r.force[2]
    assert fz == pytest.approx(r.total_mass * 9.81, rel=0.01)
    assert r.total_mass == pytest.approx(robot.total_mass + 0.1 * robot.trunk_mass)
