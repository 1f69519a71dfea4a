"""What the two physics backends share (issue #12): the argument checks, the command / push /
clock bookkeeping of the backend seam, the servo reference of a control period, the foot box and
the IMU's specific force.  No physics engine and no rclpy here: :mod:`heeltoe_sim.backend`
(PyBullet) and :mod:`heeltoe_sim.mujoco_backend` (MuJoCo) subclass :class:`BackendBase` and add
the world (reset, stepping, sensors); their module docstrings describe the models.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Self

import numpy as np

from heeltoe_model.robot import GRAVITY, RobotModelError, RobotParams, stand_pose, urdf_path_for
from heeltoe_msgs_py.contract import JOINT_NAMES
from heeltoe_msgs_py.types import JointCommand, Observation, Wrench

SERVO_TIME_CONSTANT = 0.01  # T_servo [s] of the joint servos (PyBullet: positionGain k_p = Δt / T_servo)
CONTACT_STIFFNESS = 1.0e6  # [N/m] per foot contact point (PyBullet's; MuJoCo maps it, see its docstring)
CONTACT_DAMPING = 2.0e4  # [N s/m] per foot contact point
SETTLE_RAMP = 0.1  # [s] gravity ramped 0 -> g after a reset (no drop impact)
SETTLE_HOLD = 0.2  # [s] then held, before t = 0
FIXED_BASE_CLEARANCE = 0.3  # [m] feet above the ground when fixed_base


class SimError(ValueError):
    """Bad input to the simulator (a command, a push, a rate); the text names value and limit."""


def _vec(name: str, value: Sequence[float] | np.ndarray, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise SimError(f"{name} must have shape ({n},); got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr)).tolist()
        raise SimError(f"{name} has non-finite values at index {bad}")
    return arr


def pitch_of(rotation: np.ndarray) -> float:
    """Pitch [rad] about +y of a rotation matrix (the middle angle of ``R = Rz Ry Rx``)."""
    return math.atan2(-rotation[2, 0], math.hypot(rotation[0, 0], rotation[1, 0]))


def check_rates(physics_rate_hz: float, control_rate_hz: float) -> tuple[float, float, int]:
    """(physics_rate_hz, control_rate_hz, substeps) or :class:`SimError`: both finite and > 0,
    ``physics_rate_hz / control_rate_hz`` an integer >= 1 (to 1e-9)."""
    for name, val in (("physics_rate_hz", physics_rate_hz), ("control_rate_hz", control_rate_hz)):
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0.0):
            raise SimError(f"{name} = {val!r} must be a finite number > 0 [Hz]")
    ratio = float(physics_rate_hz) / float(control_rate_hz)
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise SimError(
            f"physics_rate_hz / control_rate_hz = {physics_rate_hz} / {control_rate_hz} = {ratio:g} "
            "must be an integer >= 1 (physics steps per control tick)"
        )
    return float(physics_rate_hz), float(control_rate_hz), n


def check_push_duration(duration: float) -> float:
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0.0):
        raise SimError(f"push duration = {duration!r} must be a finite number > 0 [s]")
    return float(duration)


def foot_corner_points(robot: RobotParams) -> np.ndarray:
    """The 8 corners of a foot box in its ankle frame [m] (heel/toe x left/right x sole/top)."""
    r = robot
    z0, z1 = -r.ankle_height, -r.ankle_height + r.foot_thickness
    return np.array(
        [
            [x, y, z]
            for x in (r.heel_offset, r.toe_offset)
            for y in (-0.5 * r.foot_width, 0.5 * r.foot_width)
            for z in (z0, z1)
        ]
    )


def servo_references(
    start: np.ndarray, slope: np.ndarray, n: int, dt: float, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """The servo reference at the start of each of the ``n`` physics steps of a control period,
    ``q_ref_i = start + slope (i dt)`` clipped into the position limits, shape (n, 12) (the
    backends' "servo timing": ``start = q* - q̇* T``, ``slope = q̇*``, ``StepOptions.command_at_end``)."""
    offsets = np.arange(n) * dt
    return np.clip(start + slope * offsets[:, None], lower, upper)


def specific_force(R: np.ndarray, v: np.ndarray, v_prev: np.ndarray, period: float) -> np.ndarray:
    """The accelerometer's reading in base_link, ``R_bᵀ (a_b - g_vec)``, ``g_vec = (0, 0, -g)``,
    with ``a_b`` the backward difference of the base_link origin's velocity over ``period``."""
    accel = (v - v_prev) / period
    return R.T @ (accel - np.array([0.0, 0.0, -GRAVITY]))


def ground_shift(
    ankles: Sequence[tuple[np.ndarray, np.ndarray]], soles: Sequence[np.ndarray], corners: np.ndarray, clearance: float
) -> np.ndarray:
    """The base shift [m] that puts the lowest foot corner at z = ``clearance`` and the soles'
    midpoint at x = y = 0: ``ankles`` the (position, rotation) of both ankle frames in odom,
    ``soles`` both sole origins, ``corners`` (8, 3) of :func:`foot_corner_points`."""
    lowest = math.inf
    for a, R in ankles:
        pts = a + corners @ R.T
        lowest = min(lowest, float(pts[:, 2].min()))
    mid = 0.5 * (soles[0] + soles[1])
    return np.array([-mid[0], -mid[1], clearance - lowest])


def add_wrench(acc: np.ndarray, j: int, w: Wrench) -> None:
    """Add foot ``j``'s (0: left, 1: right) wrench to the 12-vector ``acc`` (force, torque per foot)."""
    acc[6 * j : 6 * j + 3] += w.force
    acc[6 * j + 3 : 6 * j + 6] += w.torque


def wrench_of(acc: np.ndarray, j: int) -> Wrench:
    """Foot ``j``'s wrench in a 12-vector of :func:`add_wrench`'s layout."""
    return Wrench(force=acc[6 * j : 6 * j + 3], torque=acc[6 * j + 3 : 6 * j + 6])


class BackendBase:
    """The bookkeeping both backends share: the constructor and its checked arguments (those of
    :class:`heeltoe_sim.backend.PyBulletBackend`; a subclass refuses what its engine does not
    support in ``_check_options`` and builds its world in ``_open``), the held command, the tick clock, pushes
    (applied by the subclass's ``step``), the last observation and the context manager.
    Subclasses set ``_closed`` and define ``reset``, ``step``, ``close``, ``_base_state`` and
    ``_observe``."""

    _closed: bool

    def __init__(
        self,
        robot: RobotParams,
        physics_rate_hz: float = 1000.0,
        control_rate_hz: float = 200.0,
        gui: bool = False,
        stand_height: float = 0.55,
        push_duration: float = 0.1,
        seed: int = 0,
        *,
        fixed_base: bool = False,
        contact_stiffness: float = CONTACT_STIFFNESS,
        contact_damping: float = CONTACT_DAMPING,
    ) -> None:
        self._check_options(gui, fixed_base)
        self.robot = robot
        self.physics_rate_hz, self.control_rate_hz, self.substeps = check_rates(physics_rate_hz, control_rate_hz)
        self.physics_dt = 1.0 / self.physics_rate_hz  # Δt [s]
        self.control_period = self.substeps * self.physics_dt  # T [s]
        try:
            self.stand_q = stand_pose(robot, stand_height)
        except RobotModelError as err:
            raise SimError(f"stand_height = {stand_height}: {err}") from err
        self.stand_height = float(stand_height)
        self.push_duration = check_push_duration(push_duration)
        self.seed = int(seed)
        self.fixed_base = bool(fixed_base)
        self.contact_stiffness = float(contact_stiffness)  # [N/m] per foot contact point
        self.contact_damping = float(contact_damping)  # [N s/m]
        self.total_mass = float(robot.total_mass)
        self._lower, self._upper = robot.joint_position_bounds()
        self._urdf = str(urdf_path_for(robot))
        self._tick = 0
        self._hold: JointCommand = self.stand_command()
        self._push_force = np.zeros(3)
        self._push_steps = 0
        self._last: Observation | None = None
        self._v_prev = np.zeros(3)
        self._open(bool(gui))

    def _check_options(self, gui: bool, fixed_base: bool) -> None:
        """Refuse (:class:`SimError`) an option the engine does not support, before anything is checked or built."""

    def _open(self, gui: bool) -> None:  # pragma: no cover - overridden
        """Build the engine's world (the arguments are checked and stored by now)."""
        raise NotImplementedError

    def stand_command(self) -> JointCommand:
        """The stand pose at ``stand_height`` with zero velocity."""
        return JointCommand(self.stand_q.copy(), np.zeros(len(JOINT_NAMES)))

    @property
    def t(self) -> float:
        """Sim time of the current observation [s] (0 after ``reset``)."""
        return self._tick * self.control_period

    @property
    def tick(self) -> int:
        return self._tick

    @property
    def held_command(self) -> JointCommand:
        """The command ``step`` applies when given ``None``."""
        return self._hold

    def validate_command(self, command: JointCommand) -> JointCommand:
        """``command`` with float arrays of shape (12,), all finite; else :class:`SimError`."""
        n = len(JOINT_NAMES)
        return JointCommand(_vec("command.position", command.position, n), _vec("command.velocity", command.velocity, n))

    def push(self, force_xyz: Sequence[float] | np.ndarray, duration: float | None = None) -> None:
        """Push ``base_link`` at its centre of mass with ``force_xyz`` [N] (world axes) for
        ``duration`` [s] (default ``push_duration``), from the next physics step on."""
        force = _vec("push force", force_xyz, 3)
        d = self.push_duration if duration is None else check_push_duration(duration)
        self._push_force = force
        self._push_steps = max(1, int(round(d * self.physics_rate_hz)))

    @property
    def pushing(self) -> bool:
        return self._push_steps > 0

    @property
    def last_observation(self) -> Observation | None:
        return self._last

    def _reset_q(self, q: Sequence[float] | np.ndarray | None) -> np.ndarray:
        """The joint pose of a reset: ``q`` (default: the stand pose) clipped into the limits."""
        q0 = self.stand_q.copy() if q is None else _vec("reset q", q, len(JOINT_NAMES))
        return np.clip(q0, self._lower, self._upper)

    def _reset_hold(self, q0: np.ndarray) -> tuple[int, int]:
        """Hold ``q0``, drop any push; the (ramp, hold) physics steps of the settling
        (``SETTLE_RAMP``, ``SETTLE_HOLD``)."""
        self._hold = JointCommand(q0.copy(), np.zeros(len(JOINT_NAMES)))
        self._push_force = np.zeros(3)
        self._push_steps = 0
        n_ramp = max(1, int(round(SETTLE_RAMP * self.physics_rate_hz)))
        n_hold = int(round(SETTLE_HOLD * self.physics_rate_hz))
        return n_ramp, n_hold

    def _observation(
        self,
        joints: tuple[np.ndarray, np.ndarray, np.ndarray],
        base: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        R: np.ndarray,
        wrenches: dict[str, Wrench],
        contacts: dict[str, np.ndarray],
        soles: dict[str, np.ndarray],
    ) -> Observation:
        """The observation at ``t`` from the joints' (q, dq, tau), the base state (position,
        orientation xyzw, linear and angular velocity in odom), its rotation ``R`` and the
        feet's readings; the IMU's specific force by the backward difference of the base
        velocity over the control period (it updates the previous velocity)."""
        q, dq, tau = joints
        pos, orn, v, w = base
        f_imu = specific_force(R, v, self._v_prev, self.control_period)
        self._v_prev = v
        return Observation(
            t=self.t, q=q, dq=dq, tau=tau,
            wrench_l=wrenches["l_"], wrench_r=wrenches["r_"],
            imu_orientation=orn, imu_angular_velocity=R.T @ w, imu_linear_acceleration=f_imu,
            base_position=pos, base_orientation=orn, base_linear_velocity=v, base_angular_velocity=w,
            contact_points=contacts, sole_pose=soles,
        )

    def _settled(self) -> Observation:
        """End a reset: t = 0, the IMU's previous velocity the base's now; the observation at t = 0."""
        self._tick = 0
        self._v_prev = self._base_state()[2]
        self._last = self._observe()
        return self._last

    def _base_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def _observe(self, mean_wrench: np.ndarray | None = None) -> Observation:  # pragma: no cover - overridden
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _require_open(self) -> None:
        if self._closed:
            raise SimError("the backend is closed")

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
