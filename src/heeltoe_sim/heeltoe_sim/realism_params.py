"""The sim node's realism parameters (issue #16): engine, sensor models, model mismatch.

Their declarations (:func:`parameter_specs`, ROS-free), reading and validation are here so that
:mod:`heeltoe_sim.node` only calls three functions (``node`` is that rclpy node; this module
imports no rclpy).
Every one of them takes effect at the next ``/heeltoe_sim/reset`` (never mid-episode); a
refused value leaves the node as it was.  The models themselves are ROS-free
(:mod:`heeltoe_sim.realism`, :mod:`heeltoe_sim.engines`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from heeltoe_model.robot import RobotParams
from heeltoe_msgs_py.parameter_names import ParameterSpec
from heeltoe_sim.backend_base import CONTACT_DAMPING, CONTACT_STIFFNESS, SimError
from heeltoe_sim.engines import ENGINES, check_engine
from heeltoe_sim.realism import MAX_DELAY_TICKS, MAX_SEED, ModelMismatch, RealismError, SensorModel

PROFILES = ("custom", "nominal")
# sensor levels: parameter name -> (description, upper limit); units in heeltoe_sim.realism.NOMINAL
SENSOR_LEVELS: dict[str, str] = {
    "ft_force_noise": "ankle F/T force noise, std per sample and axis [N]",
    "ft_torque_noise": "ankle F/T torque noise, std per sample and axis [N m]",
    "ft_force_bias": "ankle F/T force bias, std of the per-episode offset per axis [N]",
    "ft_torque_bias": "ankle F/T torque bias, std of the per-episode offset per axis [N m]",
    "imu_gyro_noise_density": "IMU gyro white noise density [rad/s/sqrt(Hz)]",
    "imu_gyro_bias": "IMU gyro bias, std of the per-episode offset per axis [rad/s]",
    "imu_accel_noise_density": "IMU accelerometer white noise density [m/s^2/sqrt(Hz)]",
    "imu_accel_bias": "IMU accelerometer bias, std of the per-episode offset per axis [m/s^2]",
    "imu_orientation_noise": "IMU orientation output noise, std per sample and axis [rad]",
    "encoder_resolution": "joint encoder resolution [rad] (0 = exact)",
}
MISMATCH_RANGES: dict[str, tuple[float, float, str]] = {
    "trunk_mass_scale": (0.01, 5.0, "simulated trunk mass / robot.yaml's (the controller keeps the nominal model)"),
    "link_mass_scale": (0.01, 5.0, "simulated leg link masses / robot.yaml's"),
    "trunk_com_shift_x": (-0.2, 0.2, "simulated trunk COM shift along base_link x [m]"),
    "trunk_com_shift_y": (-0.2, 0.2, "simulated trunk COM shift along base_link y [m]"),
    "trunk_com_shift_z": (-0.2, 0.2, "simulated trunk COM shift along base_link z [m]"),
    "ground_friction": (0.05, 5.0, "foot-ground Coulomb friction coefficient (default: robot.yaml's foot_lateral_friction)"),
    "contact_stiffness": (1e3, 1e9, "foot contact stiffness per contact point [N/m]"),
    "contact_damping": (1.0, 1e7, "foot contact damping per contact point [N s/m]"),
}
NAMES = (
    ("physics_engine", "sensor_profile", "sensor_noise_scale", "sensor_delay_ticks", "sensor_seed")
    + tuple(SENSOR_LEVELS) + tuple(MISMATCH_RANGES)
)


@dataclass(frozen=True)
class Realism:
    engine: str
    sensors: SensorModel
    mismatch: ModelMismatch


def parameter_specs(robot: RobotParams) -> tuple[ParameterSpec, ...]:
    """The realism parameters in declaration order: engine, sensor models, model mismatch (their
    defaults depend on ``robot``: its friction)."""
    P = ParameterSpec
    specs = [
        P("physics_engine", "pybullet", "physics engine; applied at the next reset", choices=ENGINES),
        P("sensor_profile", "custom", "custom: the sensor parameters below (all 0 = ideal); nominal: the README's "
          "nominal levels (then the individual levels are ignored); applied at the next reset", choices=PROFILES),
        P("sensor_noise_scale", 1.0, "every sensor noise and bias level times this; applied at the next reset",
          0.0, 100.0),
        P("sensor_delay_ticks", 0, "sensor readings are this many control ticks old; applied at the next reset",
          0, MAX_DELAY_TICKS),
        P("sensor_seed", 0, "seed of the sensor noise (re-seeded every reset)", 0, MAX_SEED),
    ]
    for name, text in SENSOR_LEVELS.items():
        specs.append(P(name, 0.0, text + "; applied at the next reset", 0.0, SensorModel.LIMITS[name]))
    defaults = {
        "trunk_mass_scale": 1.0, "link_mass_scale": 1.0, "trunk_com_shift_x": 0.0, "trunk_com_shift_y": 0.0,
        "trunk_com_shift_z": 0.0, "ground_friction": float(robot.foot_lateral_friction),
        "contact_stiffness": CONTACT_STIFFNESS, "contact_damping": CONTACT_DAMPING,
    }
    for name, (lo, hi, text) in MISMATCH_RANGES.items():
        specs.append(P(name, defaults[name], text + "; applied at the next reset", lo, hi))
    return tuple(specs)


def build(values: dict[str, object], robot: RobotParams) -> Realism:
    """The realism settings of ``values`` (parameter name -> value), or :class:`RealismError` /
    :class:`SimError` naming the parameter."""
    engine = check_engine(str(values["physics_engine"]))
    profile = str(values["sensor_profile"])
    if profile not in PROFILES:
        raise RealismError(f"sensor_profile = {profile!r} must be one of {', '.join(PROFILES)}")
    for name in ("sensor_delay_ticks", "sensor_seed"):
        v = values[name]
        if isinstance(v, bool) or not isinstance(v, int):
            raise RealismError(f"{name} = {v!r} must be an integer")
    extra = {"delay_ticks": int(values["sensor_delay_ticks"]), "seed": int(values["sensor_seed"])}  # type: ignore[call-overload]
    if profile == "nominal":
        sensors = SensorModel.nominal(**extra)
    else:
        sensors = SensorModel(**{k: float(values[k]) for k in SENSOR_LEVELS}, **extra)  # type: ignore[arg-type]
    sensors = sensors.scaled(float(values["sensor_noise_scale"]))  # type: ignore[arg-type]
    f = {k: float(values[k]) for k in MISMATCH_RANGES}  # type: ignore[arg-type]
    for name in ("trunk_mass_scale", "link_mass_scale"):
        if f[name] <= 0.0:
            raise RealismError(f"{name} = {f[name]!r} must be > 0")
    mismatch = ModelMismatch(
        trunk_mass_scale=f["trunk_mass_scale"],
        link_mass_scale=f["link_mass_scale"],
        trunk_com_shift=(f["trunk_com_shift_x"], f["trunk_com_shift_y"], f["trunk_com_shift_z"]),
        ground_friction=None if f["ground_friction"] == robot.foot_lateral_friction else f["ground_friction"],
        contact_stiffness=None if f["contact_stiffness"] == CONTACT_STIFFNESS else f["contact_stiffness"],
        contact_damping=None if f["contact_damping"] == CONTACT_DAMPING else f["contact_damping"],
    )
    return Realism(engine, sensors, mismatch)


def current_values(node: Any) -> dict[str, object]:
    return {n: node.get_parameter(n).value for n in NAMES}


def read(node: Any, robot: RobotParams) -> Realism:
    return build(current_values(node), robot)


def check(node: Any, robot: RobotParams, params: list[Any]) -> str | None:
    """``None`` if the candidate ``params`` give valid realism settings, else the reason."""
    values = current_values(node)
    touched = False
    for prm in params:
        if prm.name in values:
            values[prm.name] = prm.value
            touched = True
    if not touched:
        return None
    try:
        build(values, robot)
    except (RealismError, SimError, TypeError, ValueError) as err:
        return str(err)
    return None
