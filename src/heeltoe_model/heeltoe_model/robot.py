"""The heeltoe robot model: ``config/robot.yaml`` -> :class:`RobotParams` -> URDF.

The robot is the thesis' simplified Reem-C biped (table 6.1): a trunk (``base_link``) and two
6-DoF legs.  Per leg, from the trunk down::

    base_link --hip_yaw(z)--> *_hip_yaw_link --hip_roll(x)--> *_hip_roll_link
              --hip_pitch(y)--> *_hip (thigh) --knee(y)--> *_knee (shank)
              --ankle_pitch(y)--> *_ankle_pitch_link --ankle_roll(x)--> *_ankle (foot)
              fixed: *_sole (sole plane under the ankle), *_toe, *_heel (front/back sole edges)

The three hip axes intersect at the hip point ``(0, ±hip_width/2, 0)`` of ``base_link``; the two
ankle axes intersect at the ankle point ``ankle_height`` above the sole.  With the thesis'
``ankle_height = 0`` the ankle lies on the sole centre line and the sagittal forward kinematics
is exactly eq. (2.5)–(2.7) (with ``θ_REP = -θ_thesis`` and y mirrored, see
:func:`thesis_sagittal_fk`).

Everything the planner, controller and simulator know about the robot comes from here, so they
always agree.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from heeltoe_model.joints import JOINT_NAMES, LEG_JOINTS, SIDES

GRAVITY = 9.81  # g [m/s^2]


class RobotModelError(ValueError):
    """A robot description value is missing or outside its limits."""


@dataclass(frozen=True)
class JointLimit:
    lower: float  # [rad]
    upper: float  # [rad]
    velocity: float  # [rad/s]
    effort: float  # [N m]


@dataclass(frozen=True)
class RobotParams:
    """Robot description (thesis table 6.1 + simulator data). Lengths [m], masses [kg]."""

    name: str
    thigh_length: float  # l_t
    shank_length: float  # l_s
    foot_length: float  # l_f
    foot_width: float  # u
    heel_to_ankle_ratio: float  # η
    leg_mass: float  # m_leg
    total_mass: float  # M
    hip_width: float
    ankle_height: float
    foot_thickness: float
    trunk_size: tuple[float, float, float]
    trunk_com_offset: tuple[float, float, float]
    link_masses: Mapping[str, float]
    joint_limits: Mapping[str, JointLimit]
    joint_damping: float = 0.1
    joint_friction: float = 0.0
    foot_lateral_friction: float = 1.0
    foot_rolling_friction: float = 0.0
    foot_spinning_friction: float = 0.01
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        positive = {
            "thigh_length": self.thigh_length,
            "shank_length": self.shank_length,
            "foot_length": self.foot_length,
            "foot_width": self.foot_width,
            "leg_mass": self.leg_mass,
            "total_mass": self.total_mass,
            "hip_width": self.hip_width,
            "foot_thickness": self.foot_thickness,
        }
        for key, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise RobotModelError(f"robot.{key} = {value!r} must be a finite number > 0")
        if not (0.0 < self.heel_to_ankle_ratio < 1.0):
            raise RobotModelError(
                f"robot.heel_to_ankle_ratio = {self.heel_to_ankle_ratio} must lie in (0, 1)"
            )
        if not (math.isfinite(self.ankle_height) and self.ankle_height >= 0.0):
            raise RobotModelError(f"robot.ankle_height = {self.ankle_height} must be >= 0")
        if self.trunk_mass <= 0.0:
            raise RobotModelError(
                f"robot.total_mass = {self.total_mass} must exceed 2 * leg_mass = {2 * self.leg_mass}"
            )
        missing = [k for k in LEG_LINK_MASS_KEYS if k not in self.link_masses]
        if missing:
            raise RobotModelError(f"robot.link_masses is missing {missing}")
        leg_sum = sum(float(self.link_masses[k]) for k in LEG_LINK_MASS_KEYS)
        if abs(leg_sum - self.leg_mass) > 1e-9:
            raise RobotModelError(
                f"robot.link_masses sum to {leg_sum} kg but leg_mass = {self.leg_mass} kg"
            )
        for joint in LEG_JOINTS:
            if joint not in self.joint_limits:
                raise RobotModelError(f"robot.joint_limits is missing '{joint}'")
            lim = self.joint_limits[joint]
            if not lim.lower < lim.upper:
                raise RobotModelError(
                    f"robot.joint_limits.{joint}: lower {lim.lower} must be < upper {lim.upper}"
                )

    # ---- derived values ----------------------------------------------------------------
    @property
    def leg_length(self) -> float:
        """l_t + l_s [m]: hip axis to ankle axis with the knee straight."""
        return self.thigh_length + self.shank_length

    @property
    def trunk_mass(self) -> float:
        """m_base = M - 2 m_leg [kg] (thesis: M_pend)."""
        return self.total_mass - 2.0 * self.leg_mass

    @property
    def heel_offset(self) -> float:
        """x of the heel edge in the ankle/sole frame [m]: -η l_f."""
        return -self.heel_to_ankle_ratio * self.foot_length

    @property
    def toe_offset(self) -> float:
        """x of the toe edge in the ankle/sole frame [m]: (1 - η) l_f."""
        return (1.0 - self.heel_to_ankle_ratio) * self.foot_length

    @property
    def hip_offsets(self) -> dict[str, np.ndarray]:
        """Hip point in ``base_link`` per side prefix ('l_', 'r_') [m]."""
        half = 0.5 * self.hip_width
        return {"l_": np.array([0.0, half, 0.0]), "r_": np.array([0.0, -half, 0.0])}

    def limit(self, joint_name: str) -> JointLimit:
        """Limits of a full joint name such as ``l_knee``."""
        return self.joint_limits[joint_name[2:]]

    def joint_position_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper position limits of the 12 joints in :data:`JOINT_NAMES` order."""
        lower = np.array([self.limit(n).lower for n in JOINT_NAMES])
        upper = np.array([self.limit(n).upper for n in JOINT_NAMES])
        return lower, upper

    def stand_trunk_height(self) -> float:
        """Height of ``base_link`` above the ground in the zero (straight-leg) pose [m]."""
        return self.leg_length + self.ankle_height

    def to_urdf(self) -> str:
        """The URDF text of this robot (see :func:`generate_urdf`)."""
        return generate_urdf(self)


LEG_LINK_MASS_KEYS = ("hip_yaw", "hip_roll", "thigh", "shank", "ankle_pitch", "foot")


def default_robot_config_path() -> Path:
    """``config/robot.yaml``: the installed share copy, else the source tree's."""
    env = os.environ.get("HEELTOE_ROBOT_CONFIG")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "config" / "robot.yaml"
        if candidate.is_file():
            return candidate
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory("heeltoe_model"))
        candidate = share / "config" / "robot.yaml"
        if candidate.is_file():
            return candidate
    except Exception:  # noqa: BLE001 - any lookup failure falls through to the error below
        pass
    raise RobotModelError("cannot find config/robot.yaml; set HEELTOE_ROBOT_CONFIG")


def load_robot(path: str | os.PathLike[str] | None = None) -> RobotParams:
    """Load and validate a robot description YAML (default: :func:`default_robot_config_path`)."""
    p = Path(path) if path else default_robot_config_path()
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as err:
        raise RobotModelError(f"cannot read robot config '{p}': {err}") from err
    return robot_from_dict(data, source=str(p))


def robot_from_dict(data: Mapping[str, Any], source: str = "") -> RobotParams:
    """Build :class:`RobotParams` from the YAML mapping, naming any missing key."""
    try:
        limits = {
            k: JointLimit(
                float(v["lower"]), float(v["upper"]), float(v["velocity"]), float(v["effort"])
            )
            for k, v in data["joint_limits"].items()
        }
        return RobotParams(
            name=str(data.get("name", "heeltoe_biped")),
            thigh_length=float(data["thigh_length"]),
            shank_length=float(data["shank_length"]),
            foot_length=float(data["foot_length"]),
            foot_width=float(data["foot_width"]),
            heel_to_ankle_ratio=float(data["heel_to_ankle_ratio"]),
            leg_mass=float(data["leg_mass"]),
            total_mass=float(data["total_mass"]),
            hip_width=float(data["hip_width"]),
            ankle_height=float(data.get("ankle_height", 0.0)),
            foot_thickness=float(data.get("foot_thickness", 0.03)),
            trunk_size=tuple(float(v) for v in data.get("trunk_size", (0.2, 0.32, 0.4))),  # type: ignore[arg-type]
            trunk_com_offset=tuple(float(v) for v in data.get("trunk_com_offset", (0, 0, 0))),  # type: ignore[arg-type]
            link_masses={k: float(v) for k, v in data["link_masses"].items()},
            joint_limits=limits,
            joint_damping=float(data.get("joint_damping", 0.1)),
            joint_friction=float(data.get("joint_friction", 0.0)),
            foot_lateral_friction=float(data.get("foot_lateral_friction", 1.0)),
            foot_rolling_friction=float(data.get("foot_rolling_friction", 0.0)),
            foot_spinning_friction=float(data.get("foot_spinning_friction", 0.01)),
            source=source,
        )
    except KeyError as err:
        raise RobotModelError(f"robot config {source or ''} is missing key {err}") from err


# ---------------------------------------------------------------------------------------
# URDF generation
# ---------------------------------------------------------------------------------------
def _box_inertia(mass: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (
        mass * (sy * sy + sz * sz) / 12.0,
        mass * (sx * sx + sz * sz) / 12.0,
        mass * (sx * sx + sy * sy) / 12.0,
    )


def _cyl_inertia(mass: float, radius: float, length: float) -> tuple[float, float, float]:
    ixx = mass * (3.0 * radius * radius + length * length) / 12.0
    return (ixx, ixx, 0.5 * mass * radius * radius)


def _f(v: float) -> str:
    return repr(float(v))


def _xyz(v: tuple[float, float, float] | np.ndarray) -> str:
    return " ".join(_f(x) for x in v)


def _inertial(mass: float, com: tuple[float, float, float], inertia: tuple[float, float, float]) -> str:
    ixx, iyy, izz = inertia
    return (
        f'    <inertial><origin xyz="{_xyz(com)}" rpy="0 0 0"/><mass value="{_f(mass)}"/>'
        f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>'
        "</inertial>\n"
    )


def _box_geom(size: tuple[float, float, float], center: tuple[float, float, float], collision: bool) -> str:
    geom = f'<geometry><box size="{_xyz(size)}"/></geometry>'
    out = f'    <visual><origin xyz="{_xyz(center)}" rpy="0 0 0"/>{geom}</visual>\n'
    if collision:
        out += f'    <collision><origin xyz="{_xyz(center)}" rpy="0 0 0"/>{geom}</collision>\n'
    return out


def _cyl_visual(radius: float, length: float, center: tuple[float, float, float]) -> str:
    return (
        f'    <visual><origin xyz="{_xyz(center)}" rpy="0 0 0"/>'
        f'<geometry><cylinder radius="{_f(radius)}" length="{_f(length)}"/></geometry></visual>\n'
    )


def generate_urdf(robot: RobotParams) -> str:
    """URDF of the biped described by ``robot``.

    Mass distribution: trunk ``M - 2 m_leg`` at ``trunk_com_offset``; each leg's ``m_leg``
    split over its six links per ``link_masses`` (thigh and shank as uniform cylinders, the
    foot as a uniform box l_f × u × foot_thickness whose bottom face is the sole plane and
    whose heel/toe edges are at -η l_f and (1-η) l_f from the ankle).  Fixed frames (sole,
    toe, heel) carry no mass.
    """
    parts: list[str] = [f'<?xml version="1.0"?>\n<robot name="{robot.name}">\n']
    tsx, tsy, tsz = robot.trunk_size
    com = robot.trunk_com_offset
    parts.append('  <link name="base_link">\n')
    parts.append(_inertial(robot.trunk_mass, com, _box_inertia(robot.trunk_mass, tsx, tsy, tsz)))
    parts.append(_box_geom((tsx, tsy, tsz), (com[0], com[1], com[2] + 0.5 * tsz), collision=False))
    parts.append("  </link>\n")
    for prefix in SIDES:
        parts.extend(_leg_urdf(robot, prefix))
    parts.append("</robot>\n")
    return "".join(parts)


def _leg_urdf(robot: RobotParams, prefix: str) -> list[str]:
    """The URDF elements of the leg ``prefix`` (``l_`` / ``r_``) of :func:`generate_urdf`: six
    revolute joints hip yaw -> ankle roll with their links, and the sole, toe and heel frames."""
    lt, ls, lf, u = robot.thigh_length, robot.shank_length, robot.foot_length, robot.foot_width
    m = robot.link_masses
    small = 0.02  # [m] radius of the small hip/ankle connector links (inertia only)
    foot_center_x = 0.5 * (robot.heel_offset + robot.toe_offset)
    foot_center_z = -robot.ankle_height + 0.5 * robot.foot_thickness
    parts: list[str] = []
    hip = robot.hip_offsets[prefix]

    def joint(name: str, parent: str, child: str, xyz: tuple[float, float, float], axis: str) -> None:
        lim = robot.limit(prefix + name)
        parts.append(
            f'  <joint name="{prefix}{name}" type="revolute">'
            f'<parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{_xyz(xyz)}" rpy="0 0 0"/><axis xyz="{axis}"/>'
            f'<limit lower="{_f(lim.lower)}" upper="{_f(lim.upper)}" '
            f'effort="{_f(lim.effort)}" velocity="{_f(lim.velocity)}"/>'
            f'<dynamics damping="{_f(robot.joint_damping)}" friction="{_f(robot.joint_friction)}"/>'
            "</joint>\n"
        )

    def link(name: str, body: str) -> None:
        parts.append(f'  <link name="{name}">\n{body}  </link>\n')

    def fixed(name: str, parent: str, xyz: tuple[float, float, float]) -> None:
        # An explicit zero inertial: without one PyBullet gives the link 1 kg.
        parts.append(
            f'  <link name="{name}"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0"/>'
            '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>\n'
        )
        parts.append(
            f'  <joint name="{name}_joint" type="fixed"><parent link="{parent}"/>'
            f'<child link="{name}"/><origin xyz="{_xyz(xyz)}" rpy="0 0 0"/></joint>\n'
        )

    joint("hip_yaw", "base_link", f"{prefix}hip_yaw_link", (hip[0], hip[1], hip[2]), "0 0 1")
    link(f"{prefix}hip_yaw_link", _inertial(m["hip_yaw"], (0, 0, 0), _cyl_inertia(m["hip_yaw"], small, 2 * small)))
    joint("hip_roll", f"{prefix}hip_yaw_link", f"{prefix}hip_roll_link", (0, 0, 0), "1 0 0")
    link(f"{prefix}hip_roll_link", _inertial(m["hip_roll"], (0, 0, 0), _cyl_inertia(m["hip_roll"], small, 2 * small)))
    joint("hip_pitch", f"{prefix}hip_roll_link", f"{prefix}hip", (0, 0, 0), "0 1 0")
    link(
        f"{prefix}hip",
        _inertial(m["thigh"], (0, 0, -0.5 * lt), _cyl_inertia(m["thigh"], 0.05, lt))
        + _cyl_visual(0.045, lt, (0, 0, -0.5 * lt)),
    )
    joint("knee", f"{prefix}hip", f"{prefix}knee", (0, 0, -lt), "0 1 0")
    link(
        f"{prefix}knee",
        _inertial(m["shank"], (0, 0, -0.5 * ls), _cyl_inertia(m["shank"], 0.04, ls))
        + _cyl_visual(0.04, ls, (0, 0, -0.5 * ls)),
    )
    joint("ankle_pitch", f"{prefix}knee", f"{prefix}ankle_pitch_link", (0, 0, -ls), "0 1 0")
    link(
        f"{prefix}ankle_pitch_link",
        _inertial(m["ankle_pitch"], (0, 0, 0), _cyl_inertia(m["ankle_pitch"], small, 2 * small)),
    )
    joint("ankle_roll", f"{prefix}ankle_pitch_link", f"{prefix}ankle", (0, 0, 0), "1 0 0")
    foot_size = (lf, u, robot.foot_thickness)
    foot_com = (foot_center_x, 0.0, foot_center_z)
    link(
        f"{prefix}ankle",
        _inertial(m["foot"], foot_com, _box_inertia(m["foot"], *foot_size))
        + _box_geom(foot_size, foot_com, collision=True),
    )
    z_sole = -robot.ankle_height
    fixed(f"{prefix}sole", f"{prefix}ankle", (0.0, 0.0, z_sole))
    fixed(f"{prefix}toe", f"{prefix}ankle", (robot.toe_offset, 0.0, z_sole))
    fixed(f"{prefix}heel", f"{prefix}ankle", (robot.heel_offset, 0.0, z_sole))
    return parts


def write_urdf(robot: RobotParams, path: str | os.PathLike[str]) -> Path:
    """Write the URDF of ``robot`` to ``path`` (atomically) and return the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + f".tmp{os.getpid()}")
    tmp.write_text(generate_urdf(robot))
    os.replace(tmp, out)
    return out


def urdf_path_for(robot: RobotParams, directory: str | os.PathLike[str] | None = None) -> Path:
    """A cached URDF file for ``robot`` (content-addressed, so concurrent users agree)."""
    import hashlib

    text = generate_urdf(robot)
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    base = Path(directory) if directory else Path(os.environ.get("TMPDIR", "/tmp")) / "heeltoe_urdf"
    out = base / f"{robot.name}_{digest}.urdf"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(text)
        os.replace(tmp, out)
    return out


# ---------------------------------------------------------------------------------------
# Thesis kinematics (eq. 2.5-2.7) for cross-checking the URDF
# ---------------------------------------------------------------------------------------
def thesis_sagittal_fk(
    robot: RobotParams, theta_h: float, theta_k: float, theta_a: float, side_sign: float
) -> dict[str, np.ndarray]:
    """Toe, heel and centre of foot in the trunk frame P, eq. (2.5)–(2.7), in REP-103 axes.

    The thesis measures angles positive about its +Y, which points to the robot's right, and
    its forward kinematics has the leg swinging forward for θ_h > 0.  Our joints are positive
    about +y (left), so ``q_pitch = -θ_thesis`` and the thesis' ``±w/2`` becomes
    ``side_sign * hip_width / 2`` (left = +1).  Eq. (2.5)/(2.6) use 0.5 l_f, i.e. η = 0.5; we
    write η l_f and (1 - η) l_f so that the general foot is covered (identical at η = 0.5).
    Valid for ``ankle_height = 0`` (the thesis' model: the ankle on the sole).
    """
    lt, ls = robot.thigh_length, robot.shank_length
    a1 = theta_h
    a2 = theta_h + theta_k
    a3 = theta_h + theta_k + theta_a
    x_cof = lt * math.sin(a1) + ls * math.sin(a2)
    z_cof = -lt * math.cos(a1) - ls * math.cos(a2)
    y = side_sign * 0.5 * robot.hip_width
    toe = robot.toe_offset
    heel = -robot.heel_offset
    return {
        "toe": np.array([x_cof + toe * math.cos(a3), y, z_cof + toe * math.sin(a3)]),
        "heel": np.array([x_cof - heel * math.cos(a3), y, z_cof - heel * math.sin(a3)]),
        "cof": np.array([x_cof, y, z_cof]),
    }


def stand_pose(robot: RobotParams, trunk_height: float) -> np.ndarray:
    """The 12 joint angles of the stand pose at ``trunk_height`` [m] (JOINT_NAMES order).

    Feet flat directly under the hips, trunk upright, base_link at ``trunk_height`` above the
    ground: the hip-to-ankle distance is ``d = trunk_height - ankle_height`` and the sagittal
    triangle (l_t, l_s, d) gives, by the law of cosines,

        knee = π - arccos((l_t² + l_s² - d²) / (2 l_t l_s))            (knee bend, > 0)
        hip_pitch = -arcsin(l_s sin(knee) / d)                         (thigh forward)
        ankle_pitch = -(hip_pitch + knee)                               (foot flat)

    (REP-103 signs: negative hip pitch swings the thigh forward.)  Raises
    :class:`RobotModelError` if the height is out of the leg's reach.
    """
    d = trunk_height - robot.ankle_height
    lt, ls = robot.thigh_length, robot.shank_length
    if not (abs(lt - ls) < d <= lt + ls + 1e-12):
        raise RobotModelError(
            f"trunk_height = {trunk_height} m is out of reach: the hip-ankle distance must lie in "
            f"({abs(lt - ls)}, {lt + ls}] m"
        )
    c = (lt * lt + ls * ls - d * d) / (2.0 * lt * ls)
    knee = math.pi - math.acos(max(-1.0, min(1.0, c)))
    hip = -math.asin(max(-1.0, min(1.0, ls * math.sin(knee) / d)))
    ankle = -(hip + knee)
    leg = [0.0, 0.0, hip, knee, ankle, 0.0]
    return np.array(leg + leg, dtype=float)
