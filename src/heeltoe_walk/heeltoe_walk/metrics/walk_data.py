"""Reading a walk's bag into arrays: :class:`WalkData` (one episode, lockstep re-sends dropped).

Messages are read duck-typed, so any decoder's objects work (rclpy or ``mcap_ros2``;
:func:`heeltoe_walk.bag.read_bag_any` picks the decoder).  Stamps are header stamps [s, sim
time]; a topic whose header stamps are all zero falls back to its receive times.  Joint arrays
are in ``JOINT_NAMES`` order; plan arrays use plan time τ (the first sample at 0).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import (
    JOINT_NAMES,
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

Decoded = Mapping[str, Sequence[tuple[int, Any]]]  # {topic: [(log_time_ns, msg)]}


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
    """The topics the metrics need, deserialised (:func:`heeltoe_walk.bag.read_bag_any`)."""
    from heeltoe_walk import bag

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


def _stamped(msgs: Sequence[tuple[int, Any]]) -> np.ndarray:
    """Header stamps [s] of ``msgs`` (receive times when all are unset, :func:`_stamps`)."""
    log = np.array([n for n, _ in msgs], dtype=np.int64)
    return _stamps(np.array([_sec(m.header.stamp) for _, m in msgs]), log)


def _joint_arrays(msgs: Sequence[tuple[int, Any]]) -> tuple[np.ndarray, ...]:
    """(t, q, q̇, τ, log_ns) of JointState messages naming all 12 joints (others skipped)."""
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


def _path_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(τ, position, quaternion xyzw) of a nav_msgs/Path; absolute stamps become plan time."""
    if msg is None or not msg.poses:
        return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4))
    t = np.array([_sec(p.header.stamp) for p in msg.poses])
    t = t - t[0] if t[0] >= 1.0 else t  # absolute stamps -> plan time from the first sample
    pos = np.array([_vec(p.pose.position) for p in msg.poses])
    quat = np.array([_quat(p.pose.orientation) for p in msg.poses])
    return t, pos, quat


def _read_odometry(d: WalkData, decoded: Decoded) -> None:
    odom = decoded.get(TOPIC_ODOM.name, [])
    if odom:
        d.odom_t = _stamped(odom)
        d.base_pos = np.array([_vec(m.pose.pose.position) for _, m in odom])
        d.base_quat = np.array([_quat(m.pose.pose.orientation) for _, m in odom])
    est = decoded.get(TOPIC_CONTROLLER_ODOM.name, [])
    if est:
        d.est_t = _stamped(est)
        d.est_pos = np.array([_vec(m.pose.pose.position) for _, m in est])
        d.est_quat = np.array([_quat(m.pose.pose.orientation) for _, m in est])


def _read_sensors(d: WalkData, decoded: Decoded) -> None:
    """Joint states and commands, ankle wrenches, measured and reference ZMP."""
    d.js_t, d.q, d.dq, d.tau, _ = _joint_arrays(decoded.get(TOPIC_JOINT_STATES.name, []))
    d.cmd_t, d.q_cmd, _, _, cmd_log = _joint_arrays(decoded.get(TOPIC_JOINT_COMMANDS.name, []))
    d.cmd_wall = cmd_log * 1e-9

    for side, spec in (("l_", TOPIC_L_ANKLE_FT), ("r_", TOPIC_R_ANKLE_FT)):
        msgs = decoded.get(spec.name, [])
        d.ft_t[side] = _stamped(msgs)
        d.ft_force[side] = np.array([_vec(m.wrench.force) for _, m in msgs]).reshape(-1, 3)
        d.ft_torque[side] = np.array([_vec(m.wrench.torque) for _, m in msgs]).reshape(-1, 3)

    for name, attr in ((TOPIC_ZMP_MEASURED.name, "zmp_meas"), (TOPIC_ZMP_REFERENCE.name, "zmp_ref")):
        msgs = decoded.get(name, [])
        setattr(d, attr + "_t", _stamped(msgs))
        setattr(d, attr, np.array([_vec(m.point) for _, m in msgs]).reshape(-1, 3))


def _read_plan(d: WalkData, decoded: Decoded) -> None:
    """The last plan: trunk and ZMP paths, joint trajectory, footprints and support polygons."""
    d.plan_com_t, d.plan_com_pos, d.plan_com_quat = _path_arrays(_last(decoded.get(TOPIC_PLAN_COM.name)))
    d.plan_zmp_t, d.plan_zmp, _ = _path_arrays(_last(decoded.get(TOPIC_PLAN_ZMP.name)))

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


def _read_clock_and_diagnostics(d: WalkData, decoded: Decoded) -> None:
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


def load_walk_data(source: str | os.PathLike[str] | Decoded) -> WalkData:
    """:class:`WalkData` from a bag path or a ``{topic: [(log_time_ns, msg)]}`` mapping."""
    decoded = read_walk_bag(source) if isinstance(source, (str, os.PathLike)) else source
    decoded = last_episode(decoded)
    d = WalkData(counts={k: len(v) for k, v in decoded.items()})
    decoded = drop_resends(decoded)
    _read_odometry(d, decoded)
    _read_sensors(d, decoded)
    _read_plan(d, decoded)
    _read_clock_and_diagnostics(d, decoded)
    return d
