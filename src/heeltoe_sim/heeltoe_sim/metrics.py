"""What a walk achieved, from its bag: the figures ``walk.py`` prints and the report tabulates.

Core module (no rclpy here: :func:`heeltoe_msgs_py.bag.read_bag_any` picks the bag decoder, and
:func:`load_walk_data` accepts rclpy or ``mcap_ros2``-decoded messages alike).
Messages are read duck-typed, so any decoder's objects work.

Ground truth comes from the simulator: ``/heeltoe_sim/odom`` (base pose) and ``/joint_states``
give the feet by forward kinematics (Pinocchio on the generated URDF); the ankle wrenches say
which foot carries load.

Definitions (every threshold is a module constant):

* **Fall**: trunk tilt ``acos(R_zz) >= 15°`` or trunk (base_link) height ``<= 0.4 m`` at any odom
  sample; the fall time is the first such sample.  ``completed`` = no fall; ``recording_covers_plan`` says whether the
  recording reaches the end of the plan (``steps_completed`` counts the steps).
* **Walk start** ``t0`` [s, sim time]: ``plan_params['walk_start_time']`` if given; else the stamp
  of the controller's first ``/diagnostics`` status reporting ``WALKING``; else the shift that
  aligns the first 2 mm departure of the controller's ``/heeltoe_controller/zmp_reference`` from
  its initial value with the same departure of the planned ZMP; else the first controller ZMP
  reference; else the first odom sample.  Plan time τ (stamps of the plan topics, starting at 0)
  maps to sim time ``t0 + τ``.
* **Steps completed**: step k (k = 1..N, right foot first, eq. 3.1-3.2) ends at
  ``t_start + k t_s``; counted when that instant lies before the fall (or the end of the
  recording).  ``touchdowns`` counts the contact onsets of a foot that moved forward by more than
  a quarter step since its previous contact (ground truth, for cross-checking).
* **Contact and support polygon**: a foot is in contact when its ankle F_z > 20 N; its contact
  region is the set of its four sole corners (heel/toe edge × ±u/2) whose height is within
  3 mm of the ground z = 0 (4 corners: flat; 2: the heel or toe edge the foot rotates on).  If a
  loaded foot has no corner within 3 mm of z = 0 (a sim contact offset), the corners within 3 mm
  of its lowest corner are used.  The support polygon is the convex hull of all contact regions;
  the measured ZMP counts as inside when its distance to the polygon is <= 2 mm (the tolerance
  absorbs the contact solver's penetration and the FT sensor noise).
* **ZMP tracking**: ``/heeltoe_controller/zmp_measured`` vs ``/heeltoe_controller/zmp_reference``
  matched by stamp, RMS per axis over the walk (t0 .. t0 + plan duration, before any fall).
* **Feet rotation**: sole pitch θ (about +y, eq. (2.5)-(2.7) sign convention of REP-103:
  θ > 0 lifts the heel) from FK.  Heel strike angle = ``-θ`` at a contact onset (toe up > 0); toe-off
  angle = ``max θ`` over a contact interval that ends in a lift-off.  Planned events come from FK
  of ``/heeltoe_planner/joint_trajectory`` on the ``/heeltoe_planner/com_reference`` trunk pose,
  contact = lowest sole corner within 3 mm of the ground; the k-th actual event of a foot is
  compared with the k-th planned one.
* **Energy** ``E = Σ_k Σ_j |τ_j q̇_j| Δt_k`` [J] over the walk window (mechanical work at the
  joints, positive and negative work both cost), **peak knee torque** ``max |τ_knee|`` [N m],
  **knee angle range** ``max q_knee - min q_knee`` [deg].
* **Real-time factor**: Δ(sim time of ``/clock``) / Δ(receive wall time) over the bag.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from heeltoe_msgs_py import diagnostics as dg
from heeltoe_msgs_py.contract import (
    JOINT_NAMES,
    NODE_CONTROLLER,
    SIDES,
    TOPIC_CLOCK,
    TOPIC_CONTROLLER_ODOM,
    TOPIC_DIAGNOSTICS,
    TOPIC_JOINT_COMMANDS,
    TOPIC_JOINT_STATES,
    TOPIC_L_ANKLE_FT,
    TOPIC_ODOM,
    TOPIC_PLAN_COM,
    TOPIC_PLAN_FOOTSTEPS,
    TOPIC_PLAN_JOINT_TRAJECTORY,
    TOPIC_PLAN_ZMP,
    TOPIC_R_ANKLE_FT,
    TOPIC_ZMP_MEASURED,
    TOPIC_ZMP_REFERENCE,
)
from heeltoe_msgs_py.robot import RobotParams, load_robot, urdf_path_for

_log = logging.getLogger(__name__)

FALL_TILT_DEG = 15.0  # trunk tilt that counts as a fall [deg]
FALL_HEIGHT_M = 0.4  # trunk height at or below which the robot has fallen [m]
CONTACT_FORCE_N = 20.0  # F_z above which a foot is in contact [N] (= controller's threshold)
CONTACT_HEIGHT_M = 0.003  # sole corner height that counts as touching [m]
POLYGON_TOLERANCE_M = 0.002  # ZMP distance to the support polygon still counted inside [m]
DEPARTURE_M = 0.002  # ZMP departure that marks the walk start when aligning [m]
CONTACT_GAP_S = 0.05  # contact gaps / intervals shorter than this are chatter [s]
EVENT_WINDOW_S = 0.15  # an actual heel-strike / toe-off this close to the planned one matches it [s]

# acceptance criteria (brief / README): name -> (description, threshold)
ACCEPTANCE = {
    "all_steps_without_fall": ("all planned steps completed without a fall", None),
    "final_position_within_5cm": ("final trunk position within 5 cm of the planned one", 0.05),
    "foot_pitch_within_2deg": ("heel-strike / toe-off pitch within 2° of planned", 2.0),
    "zmp_inside_support_98pct": ("measured ZMP inside the support polygon on >= 98 % of ticks", 0.98),
    "zmp_rms_20mm": ("ZMP tracking RMS <= 20 mm per axis", 20.0),
}

# thesis table 7.1 (heeltoe_planner.params.WalkParams defaults), used when no plan_params
_DEFAULT_PLAN = {
    "n_steps": 12,
    "step_length": 0.6,
    "step_time": 1.0,
    "double_support_ratio": 0.1,
    "start_time": 0.7,
    "end_time": 0.8,
    "trunk_height": 0.55,
    "step_width": 0.23,
    "heel_toe": True,
}


class MetricsError(ValueError):
    """The bag lacks what a metric needs (names the topic)."""


# ---------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------
def _sec(stamp: Any) -> float:
    return float(getattr(stamp, "sec", 0)) + 1e-9 * float(getattr(stamp, "nanosec", 0))


def _vec(v: Any) -> list[float]:
    return [float(v.x), float(v.y), float(v.z)]


def _quat(q: Any) -> list[float]:
    return [float(q.x), float(q.y), float(q.z), float(q.w)]


def _stamps(header_t: np.ndarray, log_ns: np.ndarray) -> np.ndarray:
    """Header stamps [s]; the receive times when every header stamp is zero (unset)."""
    if header_t.size and np.all(header_t == 0.0):
        return (log_ns - log_ns[0]) * 1e-9
    return header_t


def _order(names: Sequence[str]) -> np.ndarray | None:
    index = {n: i for i, n in enumerate(names)}
    if not all(n in index for n in JOINT_NAMES):
        return None
    return np.array([index[n] for n in JOINT_NAMES])


@dataclass
class WalkData:
    """Arrays of one walk (sim time [s] unless noted; joints in JOINT_NAMES order).

    Plan arrays use plan time τ (their own stamps, the first sample at 0 when the planner
    stamps relative times).
    """

    odom_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    base_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    base_quat: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # xyzw
    est_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # the controller's estimate
    est_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    est_quat: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    js_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 12)))
    dq: np.ndarray = field(default_factory=lambda: np.zeros((0, 12)))
    tau: np.ndarray = field(default_factory=lambda: np.zeros((0, 12)))
    cmd_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q_cmd: np.ndarray = field(default_factory=lambda: np.zeros((0, 12)))
    ft_t: dict[str, np.ndarray] = field(default_factory=dict)
    ft_force: dict[str, np.ndarray] = field(default_factory=dict)
    ft_torque: dict[str, np.ndarray] = field(default_factory=dict)
    zmp_meas_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    zmp_meas: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    zmp_ref_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    zmp_ref: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plan_com_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plan_com_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plan_com_quat: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    plan_traj_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plan_traj_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 12)))
    plan_zmp_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plan_zmp: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plan_footprints: list[np.ndarray] = field(default_factory=list)
    plan_support_polygons: list[np.ndarray] = field(default_factory=list)
    clock_sim: np.ndarray = field(default_factory=lambda: np.zeros(0))
    clock_wall: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [s] receive time
    cmd_wall: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [s] receive time
    diagnostics: list[dict[str, Any]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)


NEEDED_TOPICS = (
    TOPIC_ODOM.name, TOPIC_JOINT_STATES.name, TOPIC_JOINT_COMMANDS.name, TOPIC_L_ANKLE_FT.name,
    TOPIC_R_ANKLE_FT.name, TOPIC_ZMP_MEASURED.name, TOPIC_ZMP_REFERENCE.name, TOPIC_PLAN_COM.name,
    TOPIC_PLAN_JOINT_TRAJECTORY.name, TOPIC_PLAN_ZMP.name, TOPIC_PLAN_FOOTSTEPS.name,
    TOPIC_CLOCK.name, TOPIC_DIAGNOSTICS.name, TOPIC_CONTROLLER_ODOM.name,
)


def read_walk_bag(bag_path: str | os.PathLike[str]) -> dict[str, list[tuple[int, Any]]]:
    """The topics the metrics need, deserialised (:func:`heeltoe_msgs_py.bag.read_bag_any`)."""
    from heeltoe_msgs_py import bag

    return bag.read_bag_any(bag_path, topics=NEEDED_TOPICS)


def last_episode(decoded: Mapping[str, Sequence[tuple[int, Any]]]) -> dict[str, Sequence[tuple[int, Any]]]:
    """Only what was logged after the last time the sim clock went back (a ``/heeltoe_sim/reset``:
    walk.py resets the world once every node listens, so the walk is one clean episode).  Latched
    plan topics are kept whenever they arrived."""
    clock = decoded.get("/clock") or []
    cut = None
    prev = None
    for log_ns, m in clock:
        t = _sec(m.clock)
        if prev is not None and t < prev - 1e-9:
            cut = log_ns
        prev = t
    if cut is None:
        return dict(decoded)
    out: dict[str, Sequence[tuple[int, Any]]] = {}
    for topic, msgs in decoded.items():
        if topic.startswith("/heeltoe_planner/"):
            out[topic] = msgs
        else:
            out[topic] = [(n, m) for n, m in msgs if n >= cut]
    return out


def drop_resends(decoded: Mapping[str, Sequence[tuple[int, Any]]]) -> dict[str, Sequence[tuple[int, Any]]]:
    """The first message per stamp of every per-tick topic: a lockstep re-send (the sim's
    observation again, the controller's cached answer again; :mod:`heeltoe_msgs_py.lockstep`) is
    the same message twice and must not count twice."""
    out: dict[str, Sequence[tuple[int, Any]]] = {}
    for topic, msgs in decoded.items():
        if topic.startswith("/heeltoe_planner/") or topic == "/diagnostics":
            out[topic] = msgs
            continue
        keys = []
        for _, m in msgs:
            st = m.clock if topic == "/clock" else getattr(getattr(m, "header", None), "stamp", None)
            keys.append(-1 if st is None else int(st.sec) * 1_000_000_000 + int(st.nanosec))
        if not any(k > 0 for k in keys):  # unstamped: nothing to tell apart
            out[topic] = msgs
            continue
        seen: set[int] = set()
        kept = []
        for key, nm in zip(keys, msgs):
            if key >= 0 and key in seen:
                continue
            seen.add(key)
            kept.append(nm)
        out[topic] = kept
    return out


def _last(msgs: Sequence[tuple[int, Any]] | None) -> Any:
    return msgs[-1][1] if msgs else None


def load_walk_data(source: str | os.PathLike[str] | Mapping[str, Sequence[tuple[int, Any]]]) -> WalkData:
    """:class:`WalkData` from a bag path or a ``{topic: [(log_time_ns, msg)]}`` mapping."""
    decoded = read_walk_bag(source) if isinstance(source, (str, os.PathLike)) else source
    decoded = last_episode(decoded)
    d = WalkData(counts={k: len(v) for k, v in decoded.items()})
    decoded = drop_resends(decoded)

    odom = decoded.get(TOPIC_ODOM.name, [])
    if odom:
        log = np.array([n for n, _ in odom], dtype=np.int64)
        d.odom_t = _stamps(np.array([_sec(m.header.stamp) for _, m in odom]), log)
        d.base_pos = np.array([_vec(m.pose.pose.position) for _, m in odom])
        d.base_quat = np.array([_quat(m.pose.pose.orientation) for _, m in odom])
    est = decoded.get(TOPIC_CONTROLLER_ODOM.name, [])
    if est:
        log = np.array([n for n, _ in est], dtype=np.int64)
        d.est_t = _stamps(np.array([_sec(m.header.stamp) for _, m in est]), log)
        d.est_pos = np.array([_vec(m.pose.pose.position) for _, m in est])
        d.est_quat = np.array([_quat(m.pose.pose.orientation) for _, m in est])

    def joint_arrays(msgs: Sequence[tuple[int, Any]]) -> tuple[np.ndarray, ...]:
        ts, qs, vs, es, logs = [], [], [], [], []
        for log_ns, m in msgs:
            order = _order(list(m.name))
            if order is None:
                continue
            pos = np.asarray(m.position, dtype=float)
            vel = np.asarray(m.velocity, dtype=float)
            eff = np.asarray(m.effort, dtype=float)
            ts.append(_sec(m.header.stamp))
            logs.append(log_ns)
            qs.append(pos[order] if pos.size == len(m.name) else np.full(12, np.nan))
            vs.append(vel[order] if vel.size == len(m.name) else np.zeros(12))
            es.append(eff[order] if eff.size == len(m.name) else np.zeros(12))
        if not ts:
            return np.zeros(0), np.zeros((0, 12)), np.zeros((0, 12)), np.zeros((0, 12)), np.zeros(0, dtype=np.int64)
        log_arr = np.array(logs, dtype=np.int64)
        return _stamps(np.array(ts), log_arr), np.array(qs), np.array(vs), np.array(es), log_arr

    d.js_t, d.q, d.dq, d.tau, _ = joint_arrays(decoded.get(TOPIC_JOINT_STATES.name, []))
    d.cmd_t, d.q_cmd, _, _, cmd_log = joint_arrays(decoded.get(TOPIC_JOINT_COMMANDS.name, []))
    d.cmd_wall = cmd_log * 1e-9

    for side, spec in (("l_", TOPIC_L_ANKLE_FT), ("r_", TOPIC_R_ANKLE_FT)):
        msgs = decoded.get(spec.name, [])
        log = np.array([n for n, _ in msgs], dtype=np.int64)
        d.ft_t[side] = _stamps(np.array([_sec(m.header.stamp) for _, m in msgs]), log)
        d.ft_force[side] = np.array([_vec(m.wrench.force) for _, m in msgs]).reshape(-1, 3)
        d.ft_torque[side] = np.array([_vec(m.wrench.torque) for _, m in msgs]).reshape(-1, 3)

    for name, attr in ((TOPIC_ZMP_MEASURED.name, "zmp_meas"), (TOPIC_ZMP_REFERENCE.name, "zmp_ref")):
        msgs = decoded.get(name, [])
        log = np.array([n for n, _ in msgs], dtype=np.int64)
        setattr(d, attr + "_t", _stamps(np.array([_sec(m.header.stamp) for _, m in msgs]), log))
        setattr(d, attr, np.array([_vec(m.point) for _, m in msgs]).reshape(-1, 3))

    def path_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if msg is None or not msg.poses:
            return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4))
        t = np.array([_sec(p.header.stamp) for p in msg.poses])
        t = t - t[0] if t[0] >= 1.0 else t  # absolute stamps -> plan time from the first sample
        pos = np.array([_vec(p.pose.position) for p in msg.poses])
        quat = np.array([_quat(p.pose.orientation) for p in msg.poses])
        return t, pos, quat

    d.plan_com_t, d.plan_com_pos, d.plan_com_quat = path_arrays(_last(decoded.get(TOPIC_PLAN_COM.name)))
    d.plan_zmp_t, d.plan_zmp, _ = path_arrays(_last(decoded.get(TOPIC_PLAN_ZMP.name)))

    traj = _last(decoded.get(TOPIC_PLAN_JOINT_TRAJECTORY.name))
    if traj is not None and traj.points:
        order = _order(list(traj.joint_names))
        if order is not None:
            d.plan_traj_t = np.array([_sec(p.time_from_start) for p in traj.points])
            d.plan_traj_q = np.array([np.asarray(p.positions, dtype=float)[order] for p in traj.points])

    markers = _last(decoded.get(TOPIC_PLAN_FOOTSTEPS.name))
    if markers is not None:
        for m in markers.markers:
            pts = np.array([[p.x, p.y] for p in m.points]).reshape(-1, 2)
            if len(pts) < 3:
                continue
            if "support" in m.ns:
                d.plan_support_polygons.append(pts)
            elif "foot" in m.ns:
                d.plan_footprints.append(pts)

    clock = decoded.get(TOPIC_CLOCK.name, [])
    d.clock_sim = np.array([_sec(m.clock) for _, m in clock])
    d.clock_wall = np.array([n for n, _ in clock], dtype=np.int64) * 1e-9

    for log_ns, arr in decoded.get(TOPIC_DIAGNOSTICS.name, []):
        t = _sec(arr.header.stamp)
        for st in arr.status:
            level = st.level
            level = level[0] if isinstance(level, (bytes, bytearray)) else int(level)
            d.diagnostics.append(
                {
                    "t": t,
                    "wall": log_ns * 1e-9,
                    "name": str(st.name),
                    "level": int(level),
                    "message": str(st.message),
                    "values": {str(kv.key): str(kv.value) for kv in st.values},
                }
            )
    return d


# ---------------------------------------------------------------------------------------
# kinematics: sole poses by FK (Pinocchio)
# ---------------------------------------------------------------------------------------
@lru_cache(maxsize=4)
def _pin_model(urdf: str) -> Any:
    import pinocchio as pin

    return pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())


class FootKinematics:
    """Sole frames and sole corners in ``odom`` from a base pose and the 12 joint angles."""

    def __init__(self, robot: RobotParams) -> None:
        import pinocchio as pin

        self._pin = pin
        self.robot = robot
        self.model = _pin_model(str(urdf_path_for(robot)))
        self.data = self.model.createData()
        names = [self.model.names[i] for i in range(2, self.model.njoints)]
        if names != list(JOINT_NAMES):
            raise MetricsError(f"URDF joint order {names} differs from JOINT_NAMES")
        self.sole_ids = {s: self.model.getFrameId(f"{s}sole") for s in SIDES}
        half = 0.5 * robot.foot_width
        # sole corners in the sole frame: toe-left, toe-right, heel-right, heel-left
        self.corners_local = np.array(
            [
                [robot.toe_offset, half, 0.0],
                [robot.toe_offset, -half, 0.0],
                [robot.heel_offset, -half, 0.0],
                [robot.heel_offset, half, 0.0],
            ]
        )

    def soles(self, base_pos: np.ndarray, base_quat_xyzw: np.ndarray, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per side: (sole position (N, 3), sole rotation (N, 3, 3)) in odom."""
        n = len(q)
        out = {s: (np.zeros((n, 3)), np.zeros((n, 3, 3))) for s in SIDES}
        config = np.zeros(self.model.nq)
        for k in range(n):
            config[0:3] = base_pos[k]
            quat = np.asarray(base_quat_xyzw[k], dtype=float)
            norm = np.linalg.norm(quat)
            config[3:7] = quat / norm if norm > 0 else (0.0, 0.0, 0.0, 1.0)  # Pinocchio q: x y z w
            config[7:] = q[k]
            self._pin.forwardKinematics(self.model, self.data, config)
            for s, fid in self.sole_ids.items():
                m = self._pin.updateFramePlacement(self.model, self.data, fid)
                out[s][0][k] = m.translation
                out[s][1][k] = m.rotation
        return out

    def corners(self, sole_pos: np.ndarray, sole_rot: np.ndarray) -> np.ndarray:
        """Sole corners (N, 4, 3) in odom."""
        return sole_pos[:, None, :] + np.einsum("nij,kj->nki", sole_rot, self.corners_local)


def sole_pitch(rot: np.ndarray) -> np.ndarray:
    """Pitch about +y of rotations (N, 3, 3) [rad], ZYX convention: θ = atan2(-R_zx, hypot(R_xx, R_yx))."""
    return np.arctan2(-rot[:, 2, 0], np.hypot(rot[:, 0, 0], rot[:, 1, 0]))


def trunk_tilt(quat_xyzw: np.ndarray) -> np.ndarray:
    """Angle between the trunk's z axis and the vertical [rad]: acos(R_zz), R_zz = 1 - 2(x² + y²)."""
    q = np.asarray(quat_xyzw, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    rzz = 1.0 - 2.0 * (q[:, 0] ** 2 + q[:, 1] ** 2)
    return np.arccos(np.clip(rzz, -1.0, 1.0))


# ---------------------------------------------------------------------------------------
# geometry: convex hull and distance to it
# ---------------------------------------------------------------------------------------
def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2), counter-clockwise, of (M, 2) points (Andrew's monotone chain).

    Degenerate inputs give 1 vertex (a point) or 2 (a segment)."""
    pts = np.unique(np.round(np.asarray(points, dtype=float).reshape(-1, 2), 12), axis=0)
    if len(pts) <= 2:
        return pts

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    hull = np.array(lower[:-1] + upper[:-1])
    return hull if len(hull) >= 2 else pts[:1]


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    s = 0.0 if denom == 0.0 else float(np.clip((p - a) @ ab / denom, 0.0, 1.0))
    return float(np.linalg.norm(p - (a + s * ab)))


def polygon_signed_distance(point: np.ndarray, hull: np.ndarray) -> float:
    """Signed distance [m] of ``point`` to a convex CCW polygon: < 0 inside (depth), > 0 outside.

    An empty polygon gives +inf; a point or a segment (no interior) gives its distance >= 0."""
    p = np.asarray(point, dtype=float)[:2]
    k = len(hull)
    if k == 0:
        return math.inf
    if k == 1:
        return float(np.linalg.norm(p - hull[0]))
    if k == 2:
        return _segment_distance(p, hull[0], hull[1])
    edges = [(hull[i], hull[(i + 1) % k]) for i in range(k)]
    dist = min(_segment_distance(p, a, b) for a, b in edges)
    inside = all((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0 for a, b in edges)
    return -dist if inside else dist


def contact_region(corners: np.ndarray) -> np.ndarray:
    """The corners (of one loaded foot, (4, 3)) that touch: height within 3 mm of z = 0, else
    within 3 mm of the lowest corner (see the module docstring)."""
    z = corners[:, 2]
    touching = np.abs(z) <= CONTACT_HEIGHT_M
    if not np.any(touching):
        touching = z <= z.min() + CONTACT_HEIGHT_M
    return corners[touching, :2]


# ---------------------------------------------------------------------------------------
# analysis
# ---------------------------------------------------------------------------------------
def _nearest(t_src: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Index into sorted ``t_src`` of the sample nearest each ``t_query``."""
    if t_src.size == 0:
        return np.zeros(len(t_query), dtype=int)
    i = np.clip(np.searchsorted(t_src, t_query), 1, max(len(t_src) - 1, 1))
    if len(t_src) == 1:
        return np.zeros(len(t_query), dtype=int)
    left = t_src[i - 1]
    right = t_src[i]
    return np.where(np.abs(t_query - left) <= np.abs(right - t_query), i - 1, i)


def _intervals(flag: np.ndarray, t: np.ndarray, min_gap: float = CONTACT_GAP_S) -> list[tuple[int, int]]:
    """[start, end] index pairs of True runs, with gaps shorter than ``min_gap`` [s] bridged and
    runs shorter than ``min_gap`` dropped."""
    runs: list[list[int]] = []
    k, n = 0, len(flag)
    while k < n:
        if flag[k]:
            j = k
            while j + 1 < n and flag[j + 1]:
                j += 1
            if runs and t[k] - t[runs[-1][1]] < min_gap:
                runs[-1][1] = j
            else:
                runs.append([k, j])
            k = j + 1
        else:
            k += 1
    return [(a, b) for a, b in runs if t[b] - t[a] >= min_gap or b == n - 1 or a == 0]


def foot_events(t: np.ndarray, contact: np.ndarray, pitch: np.ndarray) -> dict[str, list[dict[str, float]]]:
    """Heel strikes (contact onsets after a swing: angle = -θ [deg]) and toe-offs (contact
    intervals ending in a lift-off: angle = max θ over the interval [deg]) of one foot."""
    runs = _intervals(contact, t)
    heel, toe = [], []
    for a, b in runs:
        if a > 0:  # began during the recording: a touchdown
            heel.append({"t": float(t[a]), "angle_deg": float(-math.degrees(pitch[a]))})
        if b < len(t) - 1:  # ended during the recording: a lift-off
            k = a + int(np.argmax(pitch[a : b + 1]))
            toe.append({"t": float(t[b]), "angle_deg": float(math.degrees(pitch[k])), "t_max": float(t[k])})
    return {"heel_strike": heel, "toe_off": toe}


def _interp_rows(t_src: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t, t_src, v[:, j]) for j in range(v.shape[1])], axis=1)


def _clean(value: Any) -> Any:
    """JSON-safe: numpy scalars to Python, NaN/inf to None, recursively."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_clean(v) for v in value.tolist()]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    return value


def _parse_number(text: str) -> float | str:
    try:
        return float(text)
    except (TypeError, ValueError):
        return text


@dataclass
class WalkAnalysis:
    """Per-tick ground truth and the metrics of one walk (what the report plots)."""

    data: WalkData
    plan: dict[str, Any]
    t0: float
    t0_source: str
    t_end: float  # end of the evaluated window [s]
    fall_time: float | None
    tilt: np.ndarray  # at odom_t [rad]
    # ground truth at js_t
    sole_pos: dict[str, np.ndarray]
    sole_pitch: dict[str, np.ndarray]
    contact: dict[str, np.ndarray]
    corners: dict[str, np.ndarray]  # (N, 4, 3)
    # per measured ZMP tick inside the window
    zmp_tick_t: np.ndarray
    zmp_margin: np.ndarray  # signed distance to the actual support polygon [m]
    zmp_bounds: np.ndarray  # (N, 4): x_min, x_max, y_min, y_max of the actual polygon
    support_polygons: list[np.ndarray]  # hull per tick
    # plan ground truth (plan time + t0)
    plan_t: np.ndarray
    plan_sole_pos: dict[str, np.ndarray]
    plan_sole_pitch: dict[str, np.ndarray]
    plan_contact: dict[str, np.ndarray]
    events: dict[str, dict[str, list[dict[str, float]]]]
    plan_events: dict[str, dict[str, list[dict[str, float]]]]
    metrics: dict[str, Any]


def _plan_params(plan_params: Mapping[str, Any] | None) -> dict[str, Any]:
    plan = dict(_DEFAULT_PLAN)
    try:
        from heeltoe_planner.params import WalkParams

        plan.update({k: v for k, v in WalkParams().as_dict().items() if k in plan})
    except ImportError:
        pass
    if plan_params:
        plan.update(dict(plan_params))
    plan["n_steps"] = int(plan["n_steps"])
    plan["duration"] = float(plan["start_time"]) + plan["n_steps"] * float(plan["step_time"]) + float(plan["end_time"])
    return plan


def _walk_start(d: WalkData, plan: Mapping[str, Any]) -> tuple[float, str]:
    if plan.get("walk_start_time") is not None:
        return float(plan["walk_start_time"]), "plan_params"
    for entry in d.diagnostics:
        if NODE_CONTROLLER in entry["name"]:
            state = entry["values"].get(dg.STATE, "")
            if state == "WALKING" or (not state and "WALKING" in entry["message"]):
                return float(entry["t"]), "diagnostics"
    if d.zmp_ref_t.size and d.plan_zmp_t.size:
        dev = np.linalg.norm(d.zmp_ref[:, :2] - d.zmp_ref[0, :2], axis=1) > DEPARTURE_M
        pdev = np.linalg.norm(d.plan_zmp[:, :2] - d.plan_zmp[0, :2], axis=1) > DEPARTURE_M
        if dev.any() and pdev.any():
            return float(d.zmp_ref_t[np.argmax(dev)] - d.plan_zmp_t[np.argmax(pdev)]), "zmp_alignment"
    if d.zmp_ref_t.size:
        return float(d.zmp_ref_t[0]), "first_zmp_reference"
    if d.odom_t.size:
        return float(d.odom_t[0]), "first_odom"
    raise MetricsError(f"no {TOPIC_ODOM.name} and no {TOPIC_ZMP_REFERENCE.name} messages in the bag")


def estimation_error(d: WalkData, t0: float, t_end: float) -> dict[str, Any] | None:
    """The controller's trunk estimate (``/heeltoe_controller/odom``) against the ground truth
    over the walk [t0, t_end]: position drift (|Δp| at the end, its max), orientation RMS [deg]."""
    if d.est_t.size == 0 or d.odom_t.size == 0:
        return None
    m = (d.est_t >= t0 - 1e-9) & (d.est_t <= t_end + 1e-9)
    if not m.any():
        return None
    io = _nearest(d.odom_t, d.est_t[m])
    dp = d.est_pos[m] - d.base_pos[io]
    qa, qb = d.est_quat[m], d.base_quat[io]
    dot = np.clip(np.abs(np.sum(qa * qb, axis=1)), 0.0, 1.0)
    ang = 2.0 * np.arccos(dot)
    norm = np.linalg.norm(dp, axis=1)
    return {
        "drift_final_m": float(norm[-1]),
        "drift_final_xyz_m": dp[-1].tolist(),
        "drift_max_m": float(norm.max()),
        "orientation_rms_deg": float(np.degrees(np.sqrt(np.mean(ang**2)))),
        "samples": int(m.sum()),
    }


def analyse_walk(
    source: str | os.PathLike[str] | Mapping[str, Sequence[tuple[int, Any]]] | WalkData,
    plan_params: Mapping[str, Any] | None = None,
    robot: RobotParams | None = None,
) -> WalkAnalysis:
    """Ground-truth analysis and metrics of one walk (see the module docstring)."""
    d = source if isinstance(source, WalkData) else load_walk_data(source)
    if d.odom_t.size == 0:
        raise MetricsError(f"the bag has no {TOPIC_ODOM.name} messages")
    if d.js_t.size == 0:
        raise MetricsError(f"the bag has no usable {TOPIC_JOINT_STATES.name} messages (12 named joints)")
    plan = _plan_params(plan_params)
    robot = robot or load_robot(plan.get("robot_config"))
    kin = FootKinematics(robot)
    have_plan = d.plan_com_t.size > 0
    plan_duration = float(d.plan_com_t[-1]) if have_plan else plan["duration"]

    # ---- fall ---------------------------------------------------------------------------
    tilt = trunk_tilt(d.base_quat)
    fallen = (np.degrees(tilt) >= FALL_TILT_DEG) | (d.base_pos[:, 2] <= FALL_HEIGHT_M)
    fall_time = float(d.odom_t[np.argmax(fallen)]) if fallen.any() else None
    t0, t0_source = _walk_start(d, plan)
    t_last = float(d.odom_t[-1])
    t_plan_end = t0 + plan_duration
    t_end = min(t_plan_end, t_last if fall_time is None else fall_time)

    # ---- ground truth feet at the joint-state ticks ---------------------------------------
    io = _nearest(d.odom_t, d.js_t)
    soles = kin.soles(d.base_pos[io], d.base_quat[io], d.q)
    sole_pos = {s: soles[s][0] for s in SIDES}
    pitch = {s: sole_pitch(soles[s][1]) for s in SIDES}
    corners = {s: kin.corners(*soles[s]) for s in SIDES}
    contact: dict[str, np.ndarray] = {}
    for s in SIDES:
        if d.ft_t.get(s, np.zeros(0)).size:
            contact[s] = d.ft_force[s][_nearest(d.ft_t[s], d.js_t), 2] > CONTACT_FORCE_N
        else:
            contact[s] = np.zeros(len(d.js_t), dtype=bool)

    # ---- support polygon at each measured-ZMP tick in the window --------------------------
    in_window = (d.zmp_meas_t >= t0 - 1e-9) & (d.zmp_meas_t <= t_end + 1e-9)
    tick_t = d.zmp_meas_t[in_window]
    zmp_xy = d.zmp_meas[in_window, :2]
    ij = _nearest(d.js_t, tick_t)
    margins = np.zeros(len(tick_t))
    bounds = np.full((len(tick_t), 4), np.nan)
    hulls: list[np.ndarray] = []
    for k, j in enumerate(ij):
        pts = [contact_region(corners[s][j]) for s in SIDES if contact[s][j]]
        hull = convex_hull(np.concatenate(pts)) if pts else np.zeros((0, 2))
        hulls.append(hull)
        margins[k] = polygon_signed_distance(zmp_xy[k], hull)
        if len(hull):
            bounds[k] = (hull[:, 0].min(), hull[:, 0].max(), hull[:, 1].min(), hull[:, 1].max())

    # ---- ZMP tracking -------------------------------------------------------------------
    zmp_err = np.zeros((0, 2))
    if d.zmp_ref_t.size and tick_t.size:
        ir = _nearest(d.zmp_ref_t, tick_t)
        matched = np.abs(d.zmp_ref_t[ir] - tick_t) <= 5e-4
        zmp_err = zmp_xy[matched] - d.zmp_ref[ir[matched], :2]

    # ---- feet rotation: actual and planned events ----------------------------------------
    events = {s: foot_events(d.js_t, contact[s], pitch[s]) for s in SIDES}
    plan_t = np.zeros(0)
    plan_sole_pos: dict[str, np.ndarray] = {s: np.zeros((0, 3)) for s in SIDES}
    plan_pitch: dict[str, np.ndarray] = {s: np.zeros(0) for s in SIDES}
    plan_contact: dict[str, np.ndarray] = {s: np.zeros(0, dtype=bool) for s in SIDES}
    plan_events: dict[str, dict[str, list[dict[str, float]]]] = {s: {"heel_strike": [], "toe_off": []} for s in SIDES}
    if have_plan and d.plan_traj_t.size:
        tau = d.plan_traj_t
        com = _interp_rows(d.plan_com_t, d.plan_com_pos, tau)
        quat = _interp_rows(d.plan_com_t, d.plan_com_quat, tau)  # nlerp (normalised in FK)
        psoles = kin.soles(com, quat, d.plan_traj_q)
        plan_t = tau + t0
        for s in SIDES:
            plan_sole_pos[s] = psoles[s][0]
            plan_pitch[s] = sole_pitch(psoles[s][1])
            lowest = kin.corners(*psoles[s])[:, :, 2].min(axis=1)
            plan_contact[s] = lowest <= CONTACT_HEIGHT_M
            plan_events[s] = foot_events(plan_t, plan_contact[s], plan_pitch[s])

    def in_walk(ev: list[dict[str, float]]) -> list[dict[str, float]]:
        return [e for e in ev if t0 - 1e-9 <= e["t"] <= t_end + 1e-9]

    pitch_errors: list[float] = []
    pitch_summary: dict[str, Any] = {}
    for kind in ("heel_strike", "toe_off"):
        actual_all = [e["angle_deg"] for s in SIDES for e in in_walk(events[s][kind])]
        planned_all = [e["angle_deg"] for s in SIDES for e in plan_events[s][kind] if e["t"] <= t_end + 1e-9]
        errs = []
        for s in SIDES:
            act = in_walk(events[s][kind])
            pln = [e for e in plan_events[s][kind] if e["t"] <= t_end + 1e-9]
            # match every planned event to the actual events within EVENT_WINDOW_S of it (contact
            # chatter after an impact adds short spurious events; the real one has the largest
            # angle); a planned event with no actual one counts its whole angle as the error
            for p in pln:
                near = [a["angle_deg"] for a in act if abs(a["t"] - p["t"]) <= EVENT_WINDOW_S]
                errs.append((max(near) if near else 0.0) - p["angle_deg"])
        pitch_errors += errs
        pitch_summary[kind] = {
            "count": len(actual_all),
            "planned_count": len(planned_all),
            "max_deg": max(actual_all) if actual_all else None,
            "mean_deg": float(np.mean(actual_all)) if actual_all else None,
            "planned_max_deg": max(planned_all) if planned_all else None,
            "planned_mean_deg": float(np.mean(planned_all)) if planned_all else None,
            "max_abs_error_deg": float(np.max(np.abs(errs))) if errs else None,
        }

    # ---- steps -----------------------------------------------------------------------------
    n_steps = int(plan["n_steps"])
    t_valid = t_last if fall_time is None else fall_time
    step_ends = t0 + float(plan["start_time"]) + float(plan["step_time"]) * np.arange(1, n_steps + 1)
    steps_completed = int(np.sum(step_ends <= t_valid + 1e-9))
    touchdowns = 0
    for s in SIDES:
        last_x = None
        for a, _b in _intervals(contact[s], d.js_t):
            x = float(sole_pos[s][a, 0])
            if last_x is not None and a > 0 and x - last_x > 0.25 * float(plan["step_length"]) and d.js_t[a] <= t_valid:
                touchdowns += 1
            last_x = x

    # ---- trunk: final position, distance, speed -------------------------------------------
    def x_at(t: float) -> float:
        return float(np.interp(t, d.odom_t, d.base_pos[:, 0]))

    # at the plan's end (the recording runs on for as long as walk.py takes to stop it: wall time)
    i_fin = max(0, int(np.searchsorted(d.odom_t, min(t_plan_end, t_last) + 1e-9, side="right")) - 1)
    final_pos = d.base_pos[i_fin]
    planned_final = d.plan_com_pos[-1] if have_plan else None
    final_error = float(np.linalg.norm(final_pos[:2] - planned_final[:2])) if planned_final is not None else None
    achieved_distance = float(final_pos[0] - x_at(t0))
    planned_distance = float(d.plan_com_pos[-1, 0] - d.plan_com_pos[0, 0]) if have_plan else None
    t_walk_a = t0 + float(plan["start_time"])
    t_walk_b = min(t0 + float(plan["start_time"]) + n_steps * float(plan["step_time"]), t_valid)
    speed = (x_at(t_walk_b) - x_at(t_walk_a)) / (t_walk_b - t_walk_a) if t_walk_b > t_walk_a + 1e-6 else None
    planned_speed = None
    if have_plan:
        ta, tb = float(plan["start_time"]), float(plan["start_time"]) + n_steps * float(plan["step_time"])
        xa, xb = np.interp([ta, tb], d.plan_com_t, d.plan_com_pos[:, 0])
        planned_speed = float((xb - xa) / (tb - ta))

    # ---- joints: energy, knee --------------------------------------------------------------
    w = (d.js_t >= t0 - 1e-9) & (d.js_t <= t_end + 1e-9)
    dt = np.diff(d.js_t, prepend=d.js_t[0])
    power = np.abs(d.tau * d.dq).sum(axis=1)
    energy = float(np.sum(power[w] * dt[w]))
    knees = [JOINT_NAMES.index(f"{s}knee") for s in SIDES]
    kq = d.q[w][:, knees] if w.any() else np.zeros((0, 2))
    ktau = d.tau[w][:, knees] if w.any() else np.zeros((0, 2))
    knee: dict[str, Any] = {
        "peak_torque_nm": float(np.max(np.abs(ktau))) if ktau.size else None,
        "min_deg": float(np.degrees(kq.min())) if kq.size else None,
        "max_deg": float(np.degrees(kq.max())) if kq.size else None,
    }
    knee["range_deg"] = knee["max_deg"] - knee["min_deg"] if kq.size else None

    # ---- timing ------------------------------------------------------------------------------
    rtf = None
    if d.clock_sim.size >= 2 and d.clock_wall[-1] > d.clock_wall[0]:
        rtf = float((d.clock_sim[-1] - d.clock_sim[0]) / (d.clock_wall[-1] - d.clock_wall[0]))
    controller_diag: dict[str, Any] = {}
    controller_state = None
    for entry in d.diagnostics:
        if NODE_CONTROLLER in entry["name"]:
            controller_diag.update({k: _parse_number(v) for k, v in entry["values"].items()})
            controller_state = entry["values"].get(dg.STATE, entry["message"])
    tick_wall = np.diff(d.cmd_wall[(d.cmd_t >= t0) & (d.cmd_t <= t_end)]) if d.cmd_t.size else np.zeros(0)
    timing = {
        "real_time_factor": rtf,
        "controller_diagnostics": controller_diag,
        "controller_tick_keys": {
            k: v for k, v in controller_diag.items() if any(x in k for x in ("p50", "p99", "tick", "period", "overrun", "jitter"))
        },
        "command_wall_period_ms_p50": float(np.percentile(tick_wall, 50) * 1e3) if tick_wall.size else None,
        "command_wall_period_ms_p99": float(np.percentile(tick_wall, 99) * 1e3) if tick_wall.size else None,
    }

    # ---- assemble ----------------------------------------------------------------------------
    completed = fall_time is None
    n_ticks = int(len(tick_t))
    inside_frac = float(np.mean(margins <= POLYGON_TOLERANCE_M)) if n_ticks else None
    rms = np.sqrt(np.mean(zmp_err**2, axis=0)) * 1e3 if len(zmp_err) else np.array([np.nan, np.nan])
    mx = np.max(np.abs(zmp_err), axis=0) * 1e3 if len(zmp_err) else np.array([np.nan, np.nan])
    pitch_err = float(np.max(np.abs(pitch_errors))) if pitch_errors else None
    metrics: dict[str, Any] = {
        "completed": bool(completed),
        "recording_covers_plan": bool(t_last >= t_plan_end - 0.05),
        "fell": fall_time is not None,
        "fall_time_s": None if fall_time is None else fall_time - t0,
        "fall_time_sim_s": fall_time,
        "walk_start_sim_s": t0,
        "walk_start_source": t0_source,
        "evaluated_until_s": t_end - t0,
        "plan_duration_s": plan_duration,
        "n_steps": n_steps,
        "steps_completed": steps_completed,
        "touchdowns": touchdowns,
        "final_position": final_pos.tolist(),
        "planned_final_position": None if planned_final is None else planned_final.tolist(),
        "final_position_error_m": final_error,
        "planned_distance_m": planned_distance,
        "achieved_distance_m": achieved_distance,
        "walking_speed_mps": speed,
        "planned_walking_speed_mps": planned_speed,
        "max_trunk_tilt_deg": float(np.degrees(tilt.max())),
        "estimation": estimation_error(d, t0, t_end),
        "min_trunk_height_m": float(d.base_pos[:, 2].min()),
        "zmp_rms_x_mm": float(rms[0]),
        "zmp_rms_y_mm": float(rms[1]),
        "zmp_max_error_x_mm": float(mx[0]),
        "zmp_max_error_y_mm": float(mx[1]),
        "zmp_matched_ticks": int(len(zmp_err)),
        "zmp_inside_fraction": inside_frac,
        "zmp_ticks": n_ticks,
        "zmp_max_outside_mm": float(margins.max() * 1e3) if n_ticks and np.isfinite(margins.max()) else None,
        "foot_pitch": pitch_summary,
        "foot_pitch_max_error_deg": pitch_err,
        "toe_off_max_deg": pitch_summary["toe_off"]["max_deg"],
        "toe_off_planned_max_deg": pitch_summary["toe_off"]["planned_max_deg"],
        "heel_strike_max_deg": pitch_summary["heel_strike"]["max_deg"],
        "heel_strike_planned_max_deg": pitch_summary["heel_strike"]["planned_max_deg"],
        "energy_j": energy,
        "peak_knee_torque_nm": knee["peak_torque_nm"],
        "knee_angle_min_deg": knee["min_deg"],
        "knee_angle_max_deg": knee["max_deg"],
        "knee_angle_range_deg": knee["range_deg"],
        "controller_state": controller_state,
        "timing": timing,
        "real_time_factor": rtf,
        "message_counts": dict(d.counts),
        "thresholds": {
            "fall_tilt_deg": FALL_TILT_DEG,
            "fall_height_m": FALL_HEIGHT_M,
            "contact_force_n": CONTACT_FORCE_N,
            "contact_height_m": CONTACT_HEIGHT_M,
            "polygon_tolerance_m": POLYGON_TOLERANCE_M,
        },
        "plan_params": {k: v for k, v in plan.items() if isinstance(v, (int, float, str, bool)) or v is None},
    }
    metrics["acceptance"] = acceptance(metrics)
    metrics = _clean(metrics)
    return WalkAnalysis(
        data=d, plan=plan, t0=t0, t0_source=t0_source, t_end=t_end, fall_time=fall_time, tilt=tilt,
        sole_pos=sole_pos, sole_pitch=pitch, contact=contact, corners=corners,
        zmp_tick_t=tick_t, zmp_margin=margins, zmp_bounds=bounds, support_polygons=hulls,
        plan_t=plan_t, plan_sole_pos=plan_sole_pos, plan_sole_pitch=plan_pitch, plan_contact=plan_contact,
        events=events, plan_events=plan_events, metrics=metrics,
    )


def acceptance(m: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Pass/fail of each acceptance criterion; ``pass`` is None when the bag cannot tell."""

    def entry(name: str, value: Any, ok: bool | None) -> dict[str, Any]:
        desc, thr = ACCEPTANCE[name]
        return {"description": desc, "value": value, "threshold": thr, "pass": ok}

    steps_ok = (not m["fell"]) and m["steps_completed"] >= m["n_steps"]
    fe = m.get("final_position_error_m")
    pe = m.get("foot_pitch_max_error_deg")
    fi = m.get("zmp_inside_fraction")
    rx, ry = m.get("zmp_rms_x_mm"), m.get("zmp_rms_y_mm")
    rms_ok = None
    if rx is not None and ry is not None and math.isfinite(rx) and math.isfinite(ry):
        rms_ok = rx <= 20.0 and ry <= 20.0
    return {
        "all_steps_without_fall": entry("all_steps_without_fall", f"{m['steps_completed']}/{m['n_steps']}", steps_ok),
        "final_position_within_5cm": entry("final_position_within_5cm", fe, None if fe is None else fe <= 0.05),
        "foot_pitch_within_2deg": entry("foot_pitch_within_2deg", pe, None if pe is None else pe <= 2.0),
        "zmp_inside_support_98pct": entry("zmp_inside_support_98pct", fi, None if fi is None else fi >= 0.98),
        "zmp_rms_20mm": entry("zmp_rms_20mm", [rx, ry], rms_ok),
    }


def compute_metrics(bag_path: str | os.PathLike[str], plan_params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """JSON-serialisable metrics of the walk recorded in ``bag_path`` (see the module docstring).

    ``plan_params``: the planner's parameters (``n_steps``, ``step_length``, ``step_time``,
    ``start_time``, ``end_time``, ...; defaults: thesis table 7.1), optionally
    ``walk_start_time`` [s, sim time] and ``robot_config`` (path).
    """
    return analyse_walk(Path(bag_path), plan_params).metrics


def summarise(metrics: Mapping[str, Any]) -> str:
    """A few lines for the terminal."""
    acc = metrics.get("acceptance", {})
    lines = [
        f"completed: {metrics['completed']}  steps {metrics['steps_completed']}/{metrics['n_steps']}"
        + (f"  FELL at {metrics['fall_time_s']:.2f} s" if metrics.get("fell") and metrics.get("fall_time_s") is not None else ""),
    ]

    def f(v: Any, fmt: str) -> str:
        return "n/a" if v is None else format(v, fmt)

    lines.append(
        f"distance {f(metrics['achieved_distance_m'], '.3f')} m (planned {f(metrics['planned_distance_m'], '.3f')}), "
        f"final error {f(metrics['final_position_error_m'], '.3f')} m, speed {f(metrics['walking_speed_mps'], '.3f')} m/s"
    )
    lines.append(
        f"ZMP RMS x {f(metrics['zmp_rms_x_mm'], '.1f')} mm, y {f(metrics['zmp_rms_y_mm'], '.1f')} mm; "
        f"inside support {f(None if metrics['zmp_inside_fraction'] is None else 100 * metrics['zmp_inside_fraction'], '.1f')} %"
    )
    lines.append(
        f"energy {f(metrics['energy_j'], '.1f')} J, peak knee torque {f(metrics['peak_knee_torque_nm'], '.1f')} N m, "
        f"RTF {f(metrics['real_time_factor'], '.2f')}"
    )
    for _name, e in acc.items():
        mark = {True: "PASS", False: "FAIL", None: "n/a "}[e["pass"]]
        lines.append(f"  [{mark}] {e['description']}")
    return "\n".join(lines)


def iter_metric_rows(metrics: Mapping[str, Any]) -> Iterable[tuple[str, Any, str]]:
    """(label, value, unit) rows for tables (pairs "actual (planned)" as preformatted text)."""

    def pair(a: str, b: str, fmt: str = ".2f") -> str:
        va, vb = metrics.get(a), metrics.get(b)
        return f"{'n/a' if va is None else format(va, fmt)} ({'n/a' if vb is None else format(vb, fmt)})"

    inside = metrics.get("zmp_inside_fraction")
    return [
        ("completed (no fall)", metrics.get("completed"), ""),
        ("steps completed", f"{metrics.get('steps_completed')}/{metrics.get('n_steps')}", ""),
        ("touchdowns (ground truth)", metrics.get("touchdowns"), ""),
        ("fall time", metrics.get("fall_time_s"), "s"),
        ("achieved distance (planned)", pair("achieved_distance_m", "planned_distance_m", ".3f"), "m"),
        ("final position error", metrics.get("final_position_error_m"), "m"),
        ("walking speed (planned)", pair("walking_speed_mps", "planned_walking_speed_mps", ".3f"), "m/s"),
        ("ZMP RMS x", metrics.get("zmp_rms_x_mm"), "mm"),
        ("ZMP RMS y", metrics.get("zmp_rms_y_mm"), "mm"),
        ("ZMP max error x / y", f"{metrics.get('zmp_max_error_x_mm')} / {metrics.get('zmp_max_error_y_mm')}"
         if metrics.get("zmp_max_error_x_mm") is None else
         f"{metrics['zmp_max_error_x_mm']:.1f} / {metrics['zmp_max_error_y_mm']:.1f}", "mm"),
        ("ZMP inside support polygon", None if inside is None else round(100.0 * inside, 2), "%"),
        ("ZMP max distance outside", metrics.get("zmp_max_outside_mm"), "mm"),
        ("toe-off pitch max (planned)", pair("toe_off_max_deg", "toe_off_planned_max_deg"), "deg"),
        ("heel-strike pitch max (planned)", pair("heel_strike_max_deg", "heel_strike_planned_max_deg"), "deg"),
        ("foot pitch max error", metrics.get("foot_pitch_max_error_deg"), "deg"),
        ("energy", metrics.get("energy_j"), "J"),
        ("peak knee torque", metrics.get("peak_knee_torque_nm"), "N m"),
        ("knee angle min / max", f"{metrics.get('knee_angle_min_deg')} / {metrics.get('knee_angle_max_deg')}"
         if metrics.get("knee_angle_min_deg") is None else
         f"{metrics['knee_angle_min_deg']:.1f} / {metrics['knee_angle_max_deg']:.1f}", "deg"),
        ("knee angle range", metrics.get("knee_angle_range_deg"), "deg"),
        ("max trunk tilt", metrics.get("max_trunk_tilt_deg"), "deg"),
        ("min trunk height", metrics.get("min_trunk_height_m"), "m"),
        ("real-time factor", metrics.get("real_time_factor"), ""),
    ]
