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

from heeltoe_msgs_py.contract import JOINT_NAMES
from heeltoe_msgs_py.robot import GRAVITY, RobotModelError, RobotParams, stand_pose, urdf_path_for
from heeltoe_msgs_py.types import JointCommand, Observation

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
    backends' "servo timing": ``start = q* - q̇* T``, ``slope = q̇*``, ``COMMAND_AT_END``)."""
    offsets = np.arange(n) * dt
    return np.clip(start + slope * offsets[:, None], lower, upper)


def specific_force(R: np.ndarray, v: np.ndarray, v_prev: np.ndarray, period: float) -> np.ndarray:
    """The accelerometer's reading in base_link, ``R_bᵀ (a_b - g_vec)``, ``g_vec = (0, 0, -g)``,
    with ``a_b`` the backward difference of the base_link origin's velocity over ``period``."""
    accel = (v - v_prev) / period
    return R.T @ (accel - np.array([0.0, 0.0, -GRAVITY]))


class BackendBase:
    """The bookkeeping both backends share: the checked constructor arguments (the constructor
    of :class:`heeltoe_sim.backend.PyBulletBackend`), the held command, the tick clock, pushes
    (applied by the subclass's ``step``), the last observation and the context manager.
    Subclasses set ``_closed`` and define ``reset``, ``step``, ``close``."""

    _closed: bool

    def __init__(
        self,
        robot: RobotParams,
        physics_rate_hz: float,
        control_rate_hz: float,
        stand_height: float,
        push_duration: float,
        seed: int,
        fixed_base: bool,
        contact_stiffness: float,
        contact_damping: float,
    ) -> None:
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

    def close(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _require_open(self) -> None:
        if self._closed:
            raise SimError("the backend is closed")

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
