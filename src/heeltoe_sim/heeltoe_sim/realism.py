"""Imperfect sensing and an imperfect model for the sim (issue #16).  ROS-free.

Two independent pieces, both "ideal" by default so that the default walk is bit-identical:

* :class:`SensorModel` + :class:`SensorPipeline` turn the backend's exact
  :class:`~heeltoe_msgs_py.types.Observation` into what a real robot's sensors would report:
  seeded noise and bias on the ankle force-torque sensors and the IMU, joint-encoder
  quantisation, and a delay of whole control ticks.  Ground truth (``base_*`` fields, contact
  points, sole poses: the odometry topic and the report) is never touched.
* :class:`ModelMismatch` + :func:`true_robot` give the sim a robot that differs from the
  nominal ``config/robot.yaml`` the planner and controller keep: trunk mass scale, trunk COM
  shift, leg link mass scale, ground friction; contact stiffness / damping are backend
  arguments (:func:`contact_parameters`).

Noise model (per control tick of period ``T``)
----------------------------------------------
* F/T: ``w~ = w + b + n``, ``n ~ N(0, σ²)`` white per sample and axis, ``b ~ N(0, σ_b²)`` drawn
  once per episode per axis and sensor (what is left of the offset after taring).
* IMU gyro / accelerometer, the discrete form of a continuous white noise of density ``σ_c``
  [unit/√Hz] (the IMU noise model of Kalibr / Furgale et al.): ``σ_d = σ_c / √T``; plus a
  per-episode bias ``b ~ N(0, σ_b²)``.  The orientation output (an on-board attitude filter's)
  is rotated by a small white rotation vector ``~ N(0, σ_θ²)`` per axis.
* encoders: ``q~ = r round(q / r)`` for the resolution ``r`` [rad] (17 bit: 2π / 2¹⁷ =
  4.8e-5 rad); velocities and torques are left as the sim reports them (a drive's velocity
  estimate, not differentiated here).
* delay ``d`` whole ticks: the observation stamped ``t_k`` carries the (noisy) sensor values of
  ``t_{k-d}`` (the first one repeated at the start of an episode).

Every draw comes from one ``numpy.random.Generator(PCG64(seed))`` re-created at every
:meth:`SensorPipeline.reset`, in a fixed order, so an episode's noise is a pure function of the
seed and the lockstep stream stays deterministic (two runs, two resets: the same noise).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields, replace
from typing import ClassVar

import numpy as np

from heeltoe_model.robot import RobotParams
from heeltoe_msgs_py.types import Observation, Wrench

# "nominal" sensor levels (README, "Sensor models"): a six-axis ankle sensor of the ATI Mini58
# class (SI-2800-120 calibration: F_xy 2800 N, F_z 6800 N, T 120 N m ranges, resolution ~0.5 N /
# ~0.02 N m), a Bosch BMI088-class IMU (gyro 0.014 deg/s/sqrt(Hz), accel 175 ug/sqrt(Hz)), a
# 17-bit joint encoder.
NOMINAL: dict[str, float] = {
    "ft_force_noise": 0.5,  # [N] per sample, per axis
    "ft_torque_noise": 0.02,  # [N m]
    "ft_force_bias": 2.0,  # [N] per-episode offset (std) left after taring
    "ft_torque_bias": 0.1,  # [N m]
    "imu_gyro_noise_density": math.radians(0.014),  # [rad/s/sqrt(Hz)]
    "imu_gyro_bias": math.radians(0.1),  # [rad/s] residual after the start-up calibration
    "imu_accel_noise_density": 175e-6 * 9.80665,  # [m/s^2/sqrt(Hz)]
    "imu_accel_bias": 0.02,  # [m/s^2]
    "imu_orientation_noise": math.radians(0.05),  # [rad] per sample, per axis
    "encoder_resolution": 2.0 * math.pi / 2**17,  # [rad]
}
MAX_DELAY_TICKS = 20
MAX_SEED = 2**31 - 1


class RealismError(ValueError):
    """A bad sensor-model or model-mismatch value; the text names the parameter and the limit."""


def _nonneg(name: str, value: float, hi: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and 0.0 <= v <= hi):
        raise RealismError(f"{name} = {value!r} must be a finite number in [0, {hi:g}]")
    return v


@dataclass(frozen=True)
class SensorModel:
    """Sensor imperfections (all 0 = ideal, the default).  Units in :data:`NOMINAL`."""

    ft_force_noise: float = 0.0
    ft_torque_noise: float = 0.0
    ft_force_bias: float = 0.0
    ft_torque_bias: float = 0.0
    imu_gyro_noise_density: float = 0.0
    imu_gyro_bias: float = 0.0
    imu_accel_noise_density: float = 0.0
    imu_accel_bias: float = 0.0
    imu_orientation_noise: float = 0.0
    encoder_resolution: float = 0.0
    delay_ticks: int = 0
    seed: int = 0

    # upper limits (a typo guard, far beyond any real sensor)
    LIMITS: ClassVar[dict[str, float]] = {
        "ft_force_noise": 100.0, "ft_torque_noise": 10.0, "ft_force_bias": 200.0, "ft_torque_bias": 20.0,
        "imu_gyro_noise_density": 0.1, "imu_gyro_bias": 0.5, "imu_accel_noise_density": 1.0,
        "imu_accel_bias": 2.0, "imu_orientation_noise": 0.1, "encoder_resolution": 0.05,
    }

    def __post_init__(self) -> None:
        for name, hi in self.LIMITS.items():
            object.__setattr__(self, name, _nonneg(name, getattr(self, name), hi))
        d = self.delay_ticks
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= int(d) <= MAX_DELAY_TICKS:
            raise RealismError(f"sensor_delay_ticks = {d!r} must be an integer in [0, {MAX_DELAY_TICKS}] (control ticks)")
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 0 <= int(s) <= MAX_SEED:
            raise RealismError(f"sensor_seed = {s!r} must be an integer in [0, {MAX_SEED}]")

    @classmethod
    def nominal(cls, scale: float = 1.0, **overrides: object) -> SensorModel:
        """The nominal levels (:data:`NOMINAL`) times ``scale`` (delay and seed from ``overrides``)."""
        scale = _nonneg("sensor noise scale", scale, 100.0)
        values: dict[str, object] = {k: v * scale for k, v in NOMINAL.items()}
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]

    def scaled(self, scale: float) -> SensorModel:
        """Every noise and bias level times ``scale`` (resolution, delay and seed unchanged)."""
        scale = _nonneg("sensor_noise_scale", scale, 100.0)
        return replace(self, **{k: getattr(self, k) * scale for k in self.LIMITS if k != "encoder_resolution"})

    @property
    def ideal(self) -> bool:
        return all(getattr(self, k) == 0.0 for k in self.LIMITS) and self.delay_ticks == 0


def _small_rotation_quat(rotvec: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) of the rotation vector ``rotvec`` [rad]."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.array([0.5 * rotvec[0], 0.5 * rotvec[1], 0.5 * rotvec[2], 1.0])
    axis = rotvec / angle
    s = math.sin(0.5 * angle)
    return np.array([axis[0] * s, axis[1] * s, axis[2] * s, math.cos(0.5 * angle)])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


class SensorPipeline:
    """Applies a :class:`SensorModel` to the backend's observations (one per control tick)."""

    def __init__(self, model: SensorModel, control_period: float) -> None:
        if not (math.isfinite(control_period) and control_period > 0.0):
            raise RealismError(f"control period = {control_period!r} must be > 0 [s]")
        self.model = model
        self.control_period = float(control_period)
        self._rng = np.random.Generator(np.random.PCG64(model.seed))
        self._buffer: deque[Observation] = deque()
        self._bias = np.zeros(18)

    def reset(self, obs: Observation) -> Observation:
        """Start an episode (re-seeds: every episode's noise is the same) at observation ``obs``."""
        m = self.model
        self._rng = np.random.Generator(np.random.PCG64(m.seed))
        sig_b = np.array([m.ft_force_bias] * 3 + [m.ft_torque_bias] * 3 + [m.ft_force_bias] * 3
                         + [m.ft_torque_bias] * 3 + [m.imu_gyro_bias] * 3 + [m.imu_accel_bias] * 3)
        self._bias = self._rng.standard_normal(18) * sig_b
        self._buffer = deque()
        return self.apply(obs)

    def apply(self, obs: Observation) -> Observation:
        """The observation the sensors report at ``obs.t`` (the ground-truth fields unchanged)."""
        m = self.model
        if m.ideal:
            return obs
        noisy = self._corrupt(obs)
        self._buffer.append(noisy)
        while len(self._buffer) > m.delay_ticks + 1:
            self._buffer.popleft()
        old = self._buffer[0]  # d ticks old (or the episode's first, until d ticks have passed)
        return replace(
            obs,
            q=old.q, dq=old.dq, tau=old.tau, wrench_l=old.wrench_l, wrench_r=old.wrench_r,
            imu_orientation=old.imu_orientation, imu_angular_velocity=old.imu_angular_velocity,
            imu_linear_acceleration=old.imu_linear_acceleration,
        )

    def _corrupt(self, obs: Observation) -> Observation:
        m = self.model
        rng = self._rng
        # one fixed draw order per tick (12 F/T + 3 gyro + 3 accel + 3 orientation), so the stream
        # is reproducible whatever the levels are
        n = rng.standard_normal(21)
        sig_ft = np.array([m.ft_force_noise] * 3 + [m.ft_torque_noise] * 3)
        ft = np.concatenate([obs.wrench_l.force, obs.wrench_l.torque, obs.wrench_r.force, obs.wrench_r.torque])
        ft = ft + self._bias[:12] + n[:12] * np.tile(sig_ft, 2)
        root = 1.0 / math.sqrt(self.control_period)
        gyro = obs.imu_angular_velocity + self._bias[12:15] + n[12:15] * (m.imu_gyro_noise_density * root)
        acc = obs.imu_linear_acceleration + self._bias[15:18] + n[15:18] * (m.imu_accel_noise_density * root)
        orn = obs.imu_orientation
        if m.imu_orientation_noise > 0.0:
            orn = _quat_mul(orn, _small_rotation_quat(n[18:21] * m.imu_orientation_noise))
            orn = orn / np.linalg.norm(orn)
        q = obs.q
        if m.encoder_resolution > 0.0:
            q = m.encoder_resolution * np.round(q / m.encoder_resolution)
        return replace(
            obs, q=q,
            wrench_l=Wrench(force=ft[0:3], torque=ft[3:6]), wrench_r=Wrench(force=ft[6:9], torque=ft[9:12]),
            imu_orientation=orn, imu_angular_velocity=gyro, imu_linear_acceleration=acc,
        )


@dataclass(frozen=True)
class ModelMismatch:
    """How the simulated robot differs from the nominal ``config/robot.yaml`` (default: not at all).

    ``ground_friction`` None = the robot.yaml's ``foot_lateral_friction``; contact stiffness /
    damping None = the backend's constants."""

    trunk_mass_scale: float = 1.0
    trunk_com_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m] in base_link
    link_mass_scale: float = 1.0
    ground_friction: float | None = None
    contact_stiffness: float | None = None  # [N/m] per contact point
    contact_damping: float | None = None  # [N s/m] per contact point

    def __post_init__(self) -> None:
        for name in ("trunk_mass_scale", "link_mass_scale"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and 0.0 < v <= 5.0):
                raise RealismError(f"{name} = {getattr(self, name)!r} must be > 0 and <= 5")
            object.__setattr__(self, name, v)
        shift = tuple(float(c) for c in self.trunk_com_shift)
        if len(shift) != 3:
            raise RealismError(f"trunk_com_shift = {self.trunk_com_shift!r} must have 3 components")
        for axis, c in zip("xyz", shift):
            if not (math.isfinite(c) and abs(c) <= 0.2):
                raise RealismError(f"trunk_com_shift_{axis} = {c!r} must be a finite number in [-0.2, 0.2] m")
        object.__setattr__(self, "trunk_com_shift", shift)
        limits = {"ground_friction": (0.05, 5.0), "contact_stiffness": (1e3, 1e9), "contact_damping": (1.0, 1e7)}
        for name, (lo, hi) in limits.items():
            v = getattr(self, name)
            if v is None:
                continue
            v = float(v)
            if not (math.isfinite(v) and lo <= v <= hi):
                raise RealismError(f"{name} = {getattr(self, name)!r} must be a finite number in [{lo:g}, {hi:g}]")
            object.__setattr__(self, name, v)

    @property
    def none(self) -> bool:
        """No mismatch at all (the sim's robot is the nominal one)."""
        return self == ModelMismatch()


def true_robot(nominal: RobotParams, mismatch: ModelMismatch) -> RobotParams:
    """The robot the sim simulates: ``nominal`` with ``mismatch``'s masses, COM and friction.

    The leg links' masses (and so ``leg_mass``) scale by ``link_mass_scale``, the trunk's
    ``M - 2 m_leg`` by ``trunk_mass_scale``; ``total_mass`` follows.  Geometry and joint limits
    are the nominal ones.  With no mass / COM / friction mismatch it returns ``nominal`` itself.
    """
    if (mismatch.trunk_mass_scale == 1.0 and mismatch.link_mass_scale == 1.0
            and mismatch.trunk_com_shift == (0.0, 0.0, 0.0) and mismatch.ground_friction is None):
        return nominal
    links = {k: float(v) * mismatch.link_mass_scale for k, v in nominal.link_masses.items()}
    leg_mass = nominal.leg_mass * mismatch.link_mass_scale
    trunk = nominal.trunk_mass * mismatch.trunk_mass_scale
    c0, s0 = nominal.trunk_com_offset, mismatch.trunk_com_shift
    com = (float(c0[0]) + s0[0], float(c0[1]) + s0[1], float(c0[2]) + s0[2])
    friction = nominal.foot_lateral_friction if mismatch.ground_friction is None else mismatch.ground_friction
    return replace(
        nominal,
        name=nominal.name,
        link_masses=links,
        leg_mass=leg_mass,
        total_mass=trunk + 2.0 * leg_mass,
        trunk_com_offset=com,
        foot_lateral_friction=friction,
    )


def sensor_model_fields() -> tuple[str, ...]:
    """Names of the :class:`SensorModel` fields (for the node's parameter table)."""
    return tuple(f.name for f in fields(SensorModel))
