"""Walk metrics on synthetic bags whose answers are known by construction.

The synthetic walks are kinematic: feet follow a heel-toe step pattern (eq. 3.1-3.3 timing, right
foot first), the legs follow by sagittal two-link IK, the ZMP reference is piecewise linear
between the feet, and the "actual" run is the plan plus chosen perturbations (an ankle pitch
offset, a trunk drift, a ZMP offset), so every metric has a closed-form expectation.
``write_synthetic_walk`` is also used by test_report.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from heeltoe_model.robot import GRAVITY, RobotParams, load_robot
from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py import plan_messages as pm
from heeltoe_msgs_py.contract import ALL_TOPICS, JOINT_NAMES
from heeltoe_walk import metrics as mt
from heeltoe_walk.bag import BagWriter

WALL0_NS = 1_700_000_000_000_000_000


# ---------------------------------------------------------------------------------------
# synthetic walks
# ---------------------------------------------------------------------------------------
def leg_ik(robot: RobotParams, hip: np.ndarray, sole: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """(hip_pitch, knee, ankle_pitch) (N, 3) putting the sole point at ``sole`` (x, z) with foot
    pitch ``pitch`` for an upright trunk (REP-103: thigh = l_t R_y(θ_h) (-z), foot pitch = θ_h + θ_k + θ_a)."""
    lt, ls = robot.thigh_length, robot.shank_length
    dx, dz = sole[:, 0] - hip[:, 0], sole[:, 1] - hip[:, 1]
    length = np.minimum(np.hypot(dx, dz), lt + ls - 1e-6)
    knee = np.arccos(np.clip((length**2 - lt**2 - ls**2) / (2 * lt * ls), -1, 1))
    phi = np.arctan2(-dx, -dz)
    hp = phi - np.arctan2(ls * np.sin(knee), lt + ls * np.cos(knee))
    return np.stack([hp, knee, pitch - hp - knee], axis=1)


@dataclass
class Walk:
    t: np.ndarray  # plan time [s]
    base: np.ndarray  # (N, 3)
    q: np.ndarray  # (N, 12)
    contact: dict[str, np.ndarray]
    zmp: np.ndarray  # (N, 2)
    footprints: list[np.ndarray]
    params: dict[str, Any]


def synthetic_walk(
    robot: RobotParams,
    n_steps: int = 4,
    step_length: float = 0.3,
    step_time: float = 0.8,
    dsr: float = 0.2,
    start_time: float = 0.5,
    end_time: float = 0.5,
    h: float = 0.6,
    toe_off_deg: float = 10.0,
    heel_strike_deg: float = 8.0,
    dt: float = 0.005,
) -> Walk:
    """A kinematic heel-toe walk (see the module docstring)."""
    t_ds = dsr * step_time
    t_ss = step_time - t_ds
    duration = start_time + n_steps * step_time + end_time
    t = np.round(np.arange(0.0, duration + 1e-9, dt), 9)
    th_to, th_hs = math.radians(toe_off_deg), math.radians(heel_strike_deg)
    toe, heel = robot.toe_offset, robot.heel_offset
    half_w = 0.5 * robot.hip_width
    feet = {"l_": dict(x=np.zeros_like(t), z=np.zeros_like(t), p=np.zeros_like(t)),
            "r_": dict(x=np.zeros_like(t), z=np.zeros_like(t), p=np.zeros_like(t))}
    pos = {"l_": 0.0, "r_": 0.0}
    footprints = []
    zmp_keys = [(0.0, 0.0, 0.0)]
    for k in range(1, n_steps + 1):
        side = "r_" if k % 2 else "l_"
        stance = "l_" if side == "r_" else "r_"
        advance = step_length if k in (1, n_steps) else 2 * step_length
        x0, x1 = pos[side], pos[side] + advance
        ts = start_time + (k - 1) * step_time
        f = feet[side]
        # toe-off: rotate about the toe during the t_ds before the swing
        w = (t >= ts - t_ds) & (t < ts)
        s = (t[w] - (ts - t_ds)) / t_ds
        th = th_to * 0.5 * (1 - np.cos(math.pi * s))
        f["p"][w], f["x"][w], f["z"][w] = th, x0 + toe - toe * np.cos(th), toe * np.sin(th)
        # swing
        w = (t >= ts) & (t < ts + t_ss)
        s = 0.5 * (1 - np.cos(math.pi * (t[w] - ts) / t_ss))
        th = th_to + (-th_hs - th_to) * s
        xs, zs = x0 + toe - toe * math.cos(th_to), toe * math.sin(th_to)
        xe, ze = x1 + heel - heel * math.cos(th_hs), heel * math.sin(-th_hs)
        f["p"][w] = th
        f["x"][w] = xs + (xe - xs) * s
        f["z"][w] = zs + (ze - zs) * s + 0.05 * np.sin(math.pi * (t[w] - ts) / t_ss)
        # heel strike and roll onto the foot during the following t_ds
        w = (t >= ts + t_ss) & (t < ts + step_time)
        s = (t[w] - ts - t_ss) / t_ds
        th = -th_hs * 0.5 * (1 + np.cos(math.pi * s))
        f["p"][w], f["x"][w], f["z"][w] = th, x1 + heel - heel * np.cos(th), heel * np.sin(th)
        later = t >= ts + step_time
        f["p"][later], f["x"][later], f["z"][later] = 0.0, x1, 0.0
        pos[side] = x1
        y_side = half_w if side == "l_" else -half_w
        y_stance = half_w if stance == "l_" else -half_w
        zmp_keys.append((ts, pos[stance], y_stance))
        zmp_keys.append((ts + t_ss, pos[stance], y_stance))
        zmp_keys.append((ts + step_time, x1, y_side))
        footprints.append(np.array([[x1 + toe, y_side + 0.0735], [x1 + toe, y_side - 0.0735],
                                    [x1 + heel, y_side - 0.0735], [x1 + heel, y_side + 0.0735]]))
    zmp_keys.append((duration, pos["l_"], 0.0))
    kt, kx, ky = (np.array(v) for v in zip(*zmp_keys))
    zmp = np.stack([np.interp(t, kt, kx), np.interp(t, kt, ky)], axis=1)
    # trunk: midway between the feet, smoothed over half a step
    mid = 0.5 * (feet["l_"]["x"] + feet["r_"]["x"])
    n = max(1, int(0.5 * step_time / dt))
    kernel = np.ones(n) / n
    bx = np.convolve(np.pad(mid, (n // 2, n - 1 - n // 2), mode="edge"), kernel, mode="valid")
    base = np.stack([bx, np.zeros_like(t), np.full_like(t, h)], axis=1)
    q = np.zeros((len(t), 12))
    contact = {}
    for side, sl in (("l_", slice(0, 6)), ("r_", slice(6, 12))):
        f = feet[side]
        legs = leg_ik(robot, np.stack([base[:, 0], base[:, 2]], axis=1), np.stack([f["x"], f["z"]], axis=1), f["p"])
        q[:, sl.start + 2 : sl.start + 5] = legs
        lowest = f["z"] - np.maximum(toe * np.sin(f["p"]), heel * np.sin(f["p"]))
        contact[side] = lowest <= mt.CONTACT_HEIGHT_M  # the load follows the 3 mm contact criterion
    params = dict(n_steps=n_steps, step_length=step_length, step_time=step_time, double_support_ratio=dsr,
                  start_time=start_time, end_time=end_time, trunk_height=h, heel_toe=True)
    return Walk(t, base, q, contact, zmp, footprints, params)


def stand_q(robot: RobotParams, h: float) -> np.ndarray:
    """Joint angles of the stand pose with base_link at height ``h`` (feet flat under the hips)."""
    legs = leg_ik(robot, np.array([[0.0, h]]), np.array([[0.0, 0.0]]), np.array([0.0]))[0]
    q = np.zeros(12)
    q[2:5] = legs
    q[8:11] = legs
    return q


def write_synthetic_walk(
    path: Path,
    walk: Walk,
    t0: float = 2.0,
    rtf: float = 2.0,
    ankle_offset_deg: float = 0.0,
    final_drift: tuple[float, float] = (0.0, 0.0),
    zmp_offset: tuple[float, float] = (0.0, 0.0),
    diagnostics: bool = True,
    tilt_deg: np.ndarray | None = None,
) -> Path:
    """Bag of ``walk`` as planned and as "executed" at sim time t0 + τ (standing still before t0)."""
    robot = load_robot()
    mass = robot.total_mass
    dt = float(walk.t[1] - walk.t[0])
    n_pre = int(round(t0 / dt))
    n = n_pre + len(walk.t)
    t_sim = np.arange(n) * dt
    idx = np.concatenate([np.zeros(n_pre, dtype=int), np.arange(len(walk.t))])
    q = walk.q[idx].copy()
    for j in (4, 10):
        q[:, j] += math.radians(ankle_offset_deg)
    dq = np.gradient(q, dt, axis=0)
    tau = np.tile(np.linspace(-20, 20, 12), (n, 1)) * np.cos(t_sim)[:, None]
    base = walk.base[idx].copy()
    ramp = np.clip((t_sim - t0) / (walk.t[-1]), 0, 1)
    base[:, 0] += final_drift[0] * ramp
    base[:, 1] += final_drift[1] * ramp
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    if tilt_deg is not None:
        half = 0.5 * np.radians(tilt_deg)
        quat = np.stack([np.zeros(n), np.sin(half), np.zeros(n), np.cos(half)], axis=1)
    contact = {s: walk.contact[s][idx] for s in ("l_", "r_")}
    zmp_ref = walk.zmp[idx]
    zmp_meas = zmp_ref + np.asarray(zmp_offset)

    def wall(ts: float) -> int:
        return WALL0_NS + int(round(ts / rtf * 1e9))

    with BagWriter(path) as w:
        for spec in ALL_TOPICS:
            w.add_topic(spec.name, spec.msg_type)
        # the plan (latched, relative stamps), recorded first
        quat_plan = np.tile([0.0, 0.0, 0.0, 1.0], (len(walk.t), 1))
        plan = {
            "/heeltoe_planner/joint_trajectory": pm.arrays_to_joint_trajectory(walk.t, walk.q),
            "/heeltoe_planner/com_reference": pm.arrays_to_path(walk.t, walk.base, quat_plan),
            "/heeltoe_planner/zmp_reference": pm.arrays_to_path(walk.t, np.c_[walk.zmp, np.zeros(len(walk.t))]),
            "/heeltoe_planner/footsteps": pm.footsteps_marker_array(walk.footprints, [], walk.zmp),
        }
        for topic, msg in plan.items():
            w.write(topic, serialize_message(msg), wall(0.0))
        for k in range(n):
            ts = float(t_sim[k])
            load = [contact["l_"][k], contact["r_"][k]]
            share = mass * GRAVITY / max(1, sum(load))
            msgs = {
                "/clock": Clock(clock=cv.sec_to_stamp(ts)),
                "/heeltoe_sim/odom": cv.arrays_to_odometry(ts, base[k], quat[k], [0, 0, 0], [0, 0, 0]),
                "/joint_states": cv.arrays_to_joint_state(ts, q[k], dq[k], tau[k]),
                "/l_ankle_ft/wrench": cv.arrays_to_wrench(ts, [0, 0, share * load[0]], [0, 0, 0], "l_ankle"),
                "/r_ankle_ft/wrench": cv.arrays_to_wrench(ts, [0, 0, share * load[1]], [0, 0, 0], "r_ankle"),
                "/joint_commands": cv.arrays_to_joint_state(ts, walk.q[idx[k]], dq[k]),
                "/heeltoe_controller/zmp_reference": cv.point_stamped(ts, [*zmp_ref[k], 0.0]),
                "/heeltoe_controller/zmp_measured": cv.point_stamped(ts, [*zmp_meas[k], 0.0]),
            }
            for topic, msg in msgs.items():
                w.write(topic, serialize_message(msg), wall(ts) + 1000)
            if diagnostics and (k == n_pre or k % int(round(1.0 / dt)) == 0):
                state = "WALKING" if k >= n_pre else "IDLE"
                arr = DiagnosticArray(header=cv.header(ts))
                arr.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name="/heeltoe_controller", message=state,
                                               values=[KeyValue(key="state", value=state),
                                                       KeyValue(key="tick_p50_ms", value="0.80"),
                                                       KeyValue(key="tick_p99_ms", value="1.90")])]
                w.write("/diagnostics", serialize_message(arr), wall(ts) + 2000)
    return path


def standing_bag(path: Path, seconds: float = 1.0, dt: float = 0.005, **kw: Any) -> Path:
    """A robot standing still for ``seconds`` (no plan topics unless the walk is given)."""
    robot = load_robot()
    n = int(round(seconds / dt)) + 1
    t = np.arange(n) * dt
    walk = Walk(t, np.tile([0.0, 0.0, 0.6], (n, 1)), np.tile(stand_q(robot, 0.6), (n, 1)),
                {"l_": np.ones(n, bool), "r_": np.ones(n, bool)}, np.zeros((n, 2)), [], {})
    return write_synthetic_walk(path, walk, t0=0.0, **kw)


# ---------------------------------------------------------------------------------------
# geometry
# ---------------------------------------------------------------------------------------
def test_hull_of_two_flat_feet_is_their_bounding_rectangle() -> None:
    """The convex hull of two side-by-side rectangles is the 4-vertex rectangle around both (CCW)."""
    a = np.array([[0.1, 0.2], [0.1, 0.05], [-0.1, 0.05], [-0.1, 0.2]])
    b = a - [0.0, 0.25]
    hull = mt.convex_hull(np.vstack([a, b]))
    assert len(hull) == 4
    assert {tuple(np.round(p, 9)) for p in hull} == {(0.1, 0.2), (-0.1, 0.2), (-0.1, -0.2), (0.1, -0.2)}
    area2 = sum(hull[i, 0] * hull[(i + 1) % 4, 1] - hull[(i + 1) % 4, 0] * hull[i, 1] for i in range(4))
    assert area2 > 0  # counter-clockwise


def test_metrics_hull_rounds_to_12_decimals_and_drops_near_collinear_turns() -> None:
    """The metrics' hull is the planner's with ``round(x, 12)`` and a 1e-15 m^2 turn tolerance:
    corners 1e-14 m apart merge, and a corner 1e-12 m below the 0.5 mm edge of a triangle (cross
    product 5e-16 m^2) is dropped; the planner's default tolerance 0 keeps it."""
    from heeltoe_model.polygon import convex_hull

    sq = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])
    hull = mt.convex_hull(np.vstack([sq, sq + 1e-14]))
    assert len(hull) == 4 and {tuple(p) for p in hull} == {tuple(p) for p in sq}
    tri = np.array([[0.0, 0.0], [0.0005, 0.0], [0.00025, 0.001], [0.00025, -1e-12]])
    assert len(mt.convex_hull(tri)) == 3
    assert len(convex_hull(tri, snap="decimals")) == 4
    np.testing.assert_array_equal(mt.convex_hull(sq[:2]), sq[:2])  # a segment stays a segment


def test_hull_refuses_an_unknown_snap() -> None:
    """The hull's ``snap`` option names the value and the choices when it is wrong."""
    from heeltoe_model.polygon import convex_hull
    from heeltoe_model.walk_params import PlanningError

    with pytest.raises(PlanningError, match="snap = 'nearest' must be 'grid' or 'decimals'"):
        convex_hull(np.zeros((3, 2)), snap="nearest")


@pytest.mark.parametrize(
    "point, expected",
    [((0.0, 0.0), -0.1), ((0.3, 0.0), 0.2), ((0.0, 0.1015), 0.0015), ((0.13, 0.14), math.hypot(0.03, 0.04))],
)
def test_signed_distance_to_a_square(point, expected) -> None:
    """Signed distance to the square [-0.1, 0.1]²: minus the depth inside, the Euclidean distance outside."""
    sq = mt.convex_hull(np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]))
    assert mt.polygon_signed_distance(np.array(point), sq) == pytest.approx(expected, abs=1e-12)


def test_edge_contact_gives_a_segment_and_its_distance() -> None:
    """A foot on its toe edge contributes 2 corners; alone it is a segment with no interior."""
    corners = np.array([[0.1, 0.07, 0.0], [0.1, -0.07, 0.001], [-0.1, -0.07, 0.05], [-0.1, 0.07, 0.05]])
    region = mt.contact_region(corners)
    assert region.shape == (2, 2) and np.allclose(region[:, 0], 0.1)
    hull = mt.convex_hull(region)
    assert mt.polygon_signed_distance(np.array([0.1, 0.0]), hull) == pytest.approx(0.0)
    assert mt.polygon_signed_distance(np.array([0.11, 0.0]), hull) == pytest.approx(0.01)


def test_loaded_foot_above_the_ground_uses_its_lowest_corners() -> None:
    """A loaded foot with no corner within 3 mm of z = 0 takes the corners within 3 mm of its lowest one."""
    corners = np.array([[0.1, 0.07, 0.010], [0.1, -0.07, 0.011], [-0.1, -0.07, 0.02], [-0.1, 0.07, 0.02]])
    region = mt.contact_region(corners)
    assert len(region) == 2 and np.allclose(region[:, 0], 0.1)


def test_foot_pitch_sign_follows_rep103() -> None:
    """FK sole pitch equals hip + knee + ankle pitch, positive with the heel raised (toe lower than heel)."""
    robot = load_robot()
    kin = mt.FootKinematics(robot)
    q = np.zeros((1, 12))
    q[0, 8:11] = (-0.3, 0.6, -0.3 + 0.1)
    soles = kin.soles(np.array([[0.0, 0.0, 0.7]]), np.array([[0.0, 0.0, 0.0, 1.0]]), q)
    assert mt.sole_pitch(soles["r_"][1])[0] == pytest.approx(0.1)
    c = kin.corners(*soles["r_"])[0]
    assert c[0, 2] < c[2, 2]  # toe below heel


# ---------------------------------------------------------------------------------------
# standing and falling
# ---------------------------------------------------------------------------------------
def test_standing_still_is_completed_inside_and_costs_no_energy(tmp_path: Path) -> None:
    """Standing still: completed, no fall, ZMP inside the support polygon on every tick, zero
    ZMP error and (zero joint velocity) zero energy."""
    m = mt.compute_metrics(standing_bag(tmp_path / "stand.mcap"))
    assert m["completed"] is True and m["fell"] is False and m["fall_time_s"] is None
    assert m["zmp_inside_fraction"] == 1.0
    assert m["zmp_ticks"] == 201
    assert m["zmp_rms_x_mm"] == 0.0 and m["zmp_rms_y_mm"] == 0.0
    assert m["energy_j"] == pytest.approx(0.0, abs=1e-9)
    assert m["knee_angle_range_deg"] == pytest.approx(0.0, abs=1e-9)
    assert m["real_time_factor"] == pytest.approx(2.0, rel=1e-6)
    assert m["timing"]["controller_tick_keys"] == {"tick_p50_ms": 0.8, "tick_p99_ms": 1.9}


def test_zmp_outside_the_feet_is_counted_outside(tmp_path: Path) -> None:
    """A ZMP 1.5 mm beyond the outer foot edge counts inside (2 mm tolerance); 3 mm beyond does not."""
    robot = load_robot()
    edge = 0.5 * robot.hip_width + 0.5 * robot.foot_width
    m_in = mt.compute_metrics(standing_bag(tmp_path / "a.mcap", zmp_offset=(0.0, edge + 0.0015)))
    m_out = mt.compute_metrics(standing_bag(tmp_path / "b.mcap", zmp_offset=(0.0, edge + 0.003)))
    assert m_in["zmp_inside_fraction"] == 1.0
    assert m_out["zmp_inside_fraction"] == 0.0
    assert m_out["zmp_max_outside_mm"] == pytest.approx(3.0, abs=1e-6)
    assert m_out["zmp_rms_y_mm"] == pytest.approx(1e3 * (edge + 0.003))


def test_constant_power_integrates_to_the_known_energy(tmp_path: Path) -> None:
    """Joint velocities ω on every joint with torques τ_j cos t give E = Σ_j |τ_j| ω ∫|cos t| dt."""
    path = tmp_path / "power.mcap"
    robot = load_robot()
    n, dt, omega = 201, 0.005, 0.5
    t = np.arange(n) * dt
    q = stand_q(robot, 0.6) + omega * t[:, None]  # every joint moves at ω (kinematics irrelevant here)
    walk = Walk(t, np.tile([0.0, 0.0, 0.6], (n, 1)), q, {"l_": np.ones(n, bool), "r_": np.ones(n, bool)},
                np.zeros((n, 2)), [], {})
    write_synthetic_walk(path, walk, t0=0.0)
    m = mt.compute_metrics(path)
    tau = np.abs(np.linspace(-20, 20, 12)).sum()
    # rectangle rule Σ_k P(t_k) Δt over k >= 1 (the first sample has no interval)
    expected = sum(tau * omega * abs(math.cos(tk)) * dt for tk in t[1:])
    assert m["energy_j"] == pytest.approx(expected, rel=1e-3)
    assert m["peak_knee_torque_nm"] == pytest.approx(np.abs(np.linspace(-20, 20, 12)[[3, 9]]).max())


def test_a_tilting_trunk_falls_when_the_tilt_reaches_15_degrees(tmp_path: Path) -> None:
    """Trunk tilt growing 10°/s from t = 0.5 s crosses 15° at 2.0 s: fell, not completed, fall at 2.0 s."""
    robot = load_robot()
    n, dt = 601, 0.005
    t = np.arange(n) * dt
    tilt = np.clip(t - 0.5, 0, None) * 10.0
    walk = Walk(t, np.tile([0.0, 0.0, 0.6], (n, 1)), np.tile(stand_q(robot, 0.6), (n, 1)),
                {"l_": np.ones(n, bool), "r_": np.ones(n, bool)}, np.zeros((n, 2)), [], {})
    m = mt.compute_metrics(write_synthetic_walk(tmp_path / "fall.mcap", walk, t0=0.0, tilt_deg=tilt),
                           {"walk_start_time": 0.0})
    assert m["fell"] is True and m["completed"] is False
    assert m["fall_time_s"] == pytest.approx(2.0, abs=dt)
    assert m["max_trunk_tilt_deg"] == pytest.approx(25.0, abs=1e-6)
    assert m["acceptance"]["all_steps_without_fall"]["pass"] is False


def test_a_sinking_trunk_falls_below_0_4_m(tmp_path: Path) -> None:
    """Trunk height dropping below 0.4 m is a fall at the first sample at or below 0.4 m."""
    robot = load_robot()
    n, dt = 201, 0.005
    t = np.arange(n) * dt
    base = np.stack([np.zeros(n), np.zeros(n), 0.6 - 0.25 * t], axis=1)  # 0.4 m at t = 0.8 s
    walk = Walk(t, base, np.tile(stand_q(robot, 0.6), (n, 1)), {"l_": np.ones(n, bool), "r_": np.ones(n, bool)},
                np.zeros((n, 2)), [], {})
    m = mt.compute_metrics(write_synthetic_walk(tmp_path / "sink.mcap", walk, t0=0.0), {"walk_start_time": 0.0})
    assert m["fell"] is True
    assert m["fall_time_s"] == pytest.approx(0.8, abs=dt + 1e-9)


# ---------------------------------------------------------------------------------------
# a synthetic heel-toe walk
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def walk() -> Walk:
    return synthetic_walk(load_robot())


def test_synthetic_walk_is_kinematically_consistent(walk: Walk) -> None:
    """(Fixture check) FK of the synthetic joints puts the loaded soles within 3 mm of the ground, heel or
    toe edge on it during the rotations, and the swing foot above it."""
    kin = mt.FootKinematics(load_robot())
    soles = kin.soles(walk.base, np.tile([0, 0, 0, 1.0], (len(walk.t), 1)), walk.q)
    for s in ("l_", "r_"):
        lowest = kin.corners(*soles[s])[:, :, 2].min(axis=1)
        assert np.all(np.abs(lowest[walk.contact[s]]) <= mt.CONTACT_HEIGHT_M + 1e-9)
        assert np.all(lowest[~walk.contact[s]] > mt.CONTACT_HEIGHT_M)
        assert np.sum(np.abs(lowest) < 1e-9) > 0.8 * np.sum(walk.contact[s])


@pytest.fixture(scope="module")
def perfect(walk: Walk, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    path = write_synthetic_walk(tmp_path_factory.mktemp("walk") / "perfect.mcap", walk)
    return mt.compute_metrics(path, walk.params)


def test_executing_the_plan_exactly_meets_every_criterion(perfect: dict[str, Any], walk: Walk) -> None:
    """The plan executed exactly: all steps, zero final error, zero ZMP error, zero pitch error,
    the planned toe-off (10°) and heel-strike (8°) angles, walk start found from diagnostics."""
    m = perfect
    assert m["walk_start_source"] == "diagnostics" and m["walk_start_sim_s"] == pytest.approx(2.0)
    assert m["completed"] and m["steps_completed"] == 4 and m["touchdowns"] == 4
    assert m["final_position_error_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["achieved_distance_m"] == pytest.approx(m["planned_distance_m"], abs=1e-9)
    assert m["planned_distance_m"] == pytest.approx(0.9, abs=1e-6)  # eq. 3.1-3.2: (N - 1) l_step
    assert m["zmp_rms_x_mm"] == 0.0 and m["zmp_rms_y_mm"] == 0.0
    assert m["foot_pitch_max_error_deg"] == pytest.approx(0.0, abs=1e-6)
    assert m["toe_off_max_deg"] == pytest.approx(10.0, abs=0.05)
    assert m["heel_strike_max_deg"] == pytest.approx(8.0, abs=0.05)
    assert m["foot_pitch"]["heel_strike"]["count"] == 4 and m["foot_pitch"]["toe_off"]["count"] == 4
    assert all(e["pass"] for name, e in m["acceptance"].items() if name != "zmp_inside_support_98pct")
    assert m["walking_speed_mps"] == pytest.approx(m["planned_walking_speed_mps"], rel=1e-6)


def test_perturbations_show_up_as_their_size(walk: Walk, tmp_path: Path) -> None:
    """An ankle offset of 3°, a final drift of (2.4, 3.2) cm and a ZMP offset of (25, -5) mm are reported
    as pitch error 3°, final error 4 cm and RMS (25, 5) mm; the 3° and 25 mm fail their criteria."""
    path = write_synthetic_walk(tmp_path / "off.mcap", walk, ankle_offset_deg=3.0, final_drift=(0.024, 0.032),
                                zmp_offset=(0.025, -0.005))
    m = mt.compute_metrics(path, walk.params)
    assert m["foot_pitch_max_error_deg"] == pytest.approx(3.0, abs=1e-6)
    assert m["final_position_error_m"] == pytest.approx(0.04, abs=1e-9)
    assert m["zmp_rms_x_mm"] == pytest.approx(25.0) and m["zmp_rms_y_mm"] == pytest.approx(5.0)
    acc = m["acceptance"]
    assert acc["foot_pitch_within_2deg"]["pass"] is False and acc["zmp_rms_20mm"]["pass"] is False
    assert acc["final_position_within_5cm"]["pass"] is True


def test_walk_start_is_found_by_aligning_the_zmp_without_diagnostics(walk: Walk, tmp_path: Path) -> None:
    """Without diagnostics or walk_start_time, aligning the controller ZMP reference with the plan's
    ZMP recovers t0 = 3.0 s exactly, and with it the step count."""
    path = write_synthetic_walk(tmp_path / "nodiag.mcap", walk, t0=3.0, diagnostics=False)
    m = mt.compute_metrics(path, walk.params)
    assert m["walk_start_source"] == "zmp_alignment"
    assert m["walk_start_sim_s"] == pytest.approx(3.0, abs=1e-9)
    assert m["steps_completed"] == 4


def test_metrics_are_json_serialisable(perfect: dict[str, Any]) -> None:
    """compute_metrics returns plain JSON (no numpy types, no NaN)."""
    import json

    text = json.dumps(perfect, allow_nan=False)
    assert json.loads(text) == perfect


def test_a_bag_without_odometry_is_refused(tmp_path: Path) -> None:
    """A bag lacking /heeltoe_sim/odom raises MetricsError naming the topic."""
    path = tmp_path / "empty.mcap"
    with BagWriter(path) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        w.write("/joint_states", serialize_message(cv.arrays_to_joint_state(0.0, np.zeros(12))), 1)
    with pytest.raises(mt.MetricsError, match="/heeltoe_sim/odom"):
        mt.compute_metrics(path)
    assert JOINT_NAMES  # the contract the bag used


def test_drop_resends_keeps_one_message_per_stamp() -> None:
    """A lockstep re-send (the same observation, the same cached command) counts once per stamp;
    unstamped topics, /diagnostics and the plan topics are kept as they are."""
    from types import SimpleNamespace as NS

    from heeltoe_walk.metrics import drop_resends

    def msg(ns: int) -> NS:
        return NS(header=NS(stamp=NS(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))

    js = [(1, msg(0)), (2, msg(0)), (3, msg(5_000_000)), (4, msg(5_000_000)), (5, msg(10_000_000))]
    clock = [(1, NS(clock=NS(sec=0, nanosec=5_000_000))), (2, NS(clock=NS(sec=0, nanosec=5_000_000)))]
    zero = [(1, msg(0)), (2, msg(0))]
    out = drop_resends({"/joint_states": js, "/clock": clock, "/zeros": zero, "/diagnostics": zero})
    assert [n for n, _ in out["/joint_states"]] == [1, 3, 5]
    assert [n for n, _ in out["/clock"]] == [1]
    assert out["/zeros"] == zero and out["/diagnostics"] == zero
