"""numpy <-> ROS message conversions of a plan, with validation: the joint trajectory, the ZMP and
CoM paths and the footstep markers the planner publishes (latched) and the controller reads.

Each ``*_to_arrays`` function validates what it reads and raises
:class:`~heeltoe_msgs_py.types.MessageError` (naming what is wrong) for a malformed message:
length mismatch, NaN/inf, unknown, missing or duplicated joint names, non-monotonic time.  A
plan *update* re-publishes the running plan's past unchanged (``reuse``, :func:`common_prefix`).
The shared helpers (time, quaternions, validation) are in :mod:`heeltoe_msgs_py.conversions`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from heeltoe_msgs_py.contract import FRAME_ODOM, JOINT_NAMES
from heeltoe_msgs_py.conversions import _finite, _joint_order, header, quat_from_msg, stamp_to_sec
from heeltoe_msgs_py.types import MessageError


# ---- JointTrajectory -------------------------------------------------------------------------
def common_prefix(*pairs: tuple[np.ndarray, np.ndarray]) -> int:
    """The number of leading samples (rows) on which every ``(new, old)`` pair is exactly equal --
    how many of an old message's points a new message of a continued plan can take unchanged."""
    n = min(min(len(a), len(b)) for a, b in pairs)
    for a, b in pairs:
        a, b = np.asarray(a)[:n], np.asarray(b)[:n]
        same = (a == b).reshape(n, -1).all(axis=1)
        n = int(n if same.all() else np.argmin(same))
    return n


def _durations(t: np.ndarray) -> list[tuple[int, int]]:
    """(sec, nanosec) of each time [s], rounded to the nanosecond as :func:`sec_to_duration`."""
    return [divmod(int(round(v * 1e9)), 1_000_000_000) for v in t.tolist()]


def arrays_to_joint_trajectory(
    t: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray | None = None,
    names: Sequence[str] = JOINT_NAMES,
    stamp: float = 0.0,
    reuse: tuple[JointTrajectory, int] | None = None,
) -> JointTrajectory:
    """JointTrajectory with ``time_from_start = t[i]`` (positions (N, J), velocities (N, J)).
    ``reuse = (msg, n)``: the first n points are ``msg``'s point objects (the caller checked that
    they are the same samples, :func:`common_prefix`; messages are not changed once built), only
    the rest are built -- a plan update re-publishes the running plan's past unchanged."""
    t = np.asarray(t, dtype=float)
    positions = np.asarray(positions, dtype=float)
    msg = JointTrajectory()
    msg.header = header(stamp)
    msg.joint_names = list(names)
    pts: list[JointTrajectoryPoint] = list(reuse[0].points[: reuse[1]]) if reuse is not None else []
    start = len(pts)
    pos = positions[start:].tolist()
    vel = np.asarray(velocities, dtype=float)[start:].tolist() if velocities is not None else None
    for j, (sec, nsec) in enumerate(_durations(t[start:])):
        p = JointTrajectoryPoint()
        p.positions = pos[j]
        if vel is not None:
            p.velocities = vel[j]
        p.time_from_start = Duration(sec=sec, nanosec=nsec)
        pts.append(p)
    msg.points = pts
    return msg


def joint_trajectory_to_arrays(
    msg: JointTrajectory, expected: Sequence[str] = JOINT_NAMES
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(t (N,), positions (N, J), velocities (N, J) or None) in ``expected`` joint order."""
    if not msg.points:
        raise MessageError("JointTrajectory has no points")
    order = _joint_order(list(msg.joint_names), expected)
    n = len(msg.joint_names)
    t = np.array([stamp_to_sec(p.time_from_start) for p in msg.points])
    if np.any(np.diff(t) <= 0.0):
        k = int(np.flatnonzero(np.diff(t) <= 0.0)[0])
        raise MessageError(f"JointTrajectory time_from_start is not increasing at point {k + 1}")
    pos = np.empty((len(msg.points), n))
    bad_vel = [i for i, p in enumerate(msg.points) if len(p.velocities) not in (0, n)]
    if bad_vel:
        k = bad_vel[0]
        raise MessageError(
            f"JointTrajectory point {k} has {len(msg.points[k].velocities)} velocities for {n} joints"
        )
    has_vel = all(len(p.velocities) == n for p in msg.points)
    vel = np.empty((len(msg.points), n)) if has_vel else None
    for i, p in enumerate(msg.points):
        if len(p.positions) != n:
            raise MessageError(f"JointTrajectory point {i} has {len(p.positions)} positions for {n} joints")
        pos[i] = p.positions
        if vel is not None:
            vel[i] = p.velocities
    _finite("JointTrajectory.positions", pos)
    if vel is not None:
        _finite("JointTrajectory.velocities", vel)
    return t, pos[:, order], (vel[:, order] if vel is not None else None)


# ---- Path ------------------------------------------------------------------------------------
def arrays_to_path(
    t: np.ndarray,
    positions: np.ndarray,
    orientations_xyzw: np.ndarray | None = None,
    frame_id: str = FRAME_ODOM,
    reuse: tuple[Path, int] | None = None,
) -> Path:
    """nav_msgs/Path, each pose stamped with its sample time ``t[i]`` [s]; ``reuse = (msg, n)``:
    the first n poses are ``msg``'s (as in :func:`arrays_to_joint_trajectory`)."""
    t = np.asarray(t, dtype=float)
    positions = np.asarray(positions, dtype=float)
    if positions.ndim != 2 or positions.shape[1] not in (2, 3) or positions.shape[0] != t.size:
        raise MessageError(f"positions must be (N, 2|3) with N = {t.size}; got {positions.shape}")
    if not np.all(np.isfinite(t)):
        raise MessageError(f"time {t[~np.isfinite(t)][0]} is not finite")
    msg = Path()
    msg.header = header(float(t[0]) if t.size else 0.0, frame_id)
    poses: list[PoseStamped] = list(reuse[0].poses[: reuse[1]]) if reuse is not None else []
    start = len(poses)
    xyz = positions[start:].tolist()
    quats = np.asarray(orientations_xyzw, dtype=float)[start:].tolist() if orientations_xyzw is not None else None
    for j, (sec, nsec) in enumerate(_durations(t[start:])):
        ps = PoseStamped()
        ps.header.stamp.sec, ps.header.stamp.nanosec = sec, nsec
        ps.header.frame_id = frame_id
        p = xyz[j]
        pos = ps.pose.position
        pos.x, pos.y, pos.z = p[0], p[1], (p[2] if len(p) > 2 else 0.0)
        if quats is not None:
            o = ps.pose.orientation
            o.x, o.y, o.z, o.w = quats[j]
        poses.append(ps)
    msg.poses = poses
    return msg


def path_to_arrays(msg: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t (N,), positions (N, 3), orientations (N, 4) xyzw) of a Path; validated."""
    if not msg.poses:
        raise MessageError("Path has no poses")
    t = np.array([stamp_to_sec(p.header.stamp) for p in msg.poses])
    if np.any(np.diff(t) <= 0.0):
        k = int(np.flatnonzero(np.diff(t) <= 0.0)[0])
        raise MessageError(f"Path stamps are not increasing at pose {k + 1}")
    pos = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses])
    quat = np.array([quat_from_msg(p.pose.orientation) for p in msg.poses])
    _finite("Path positions", pos)
    _finite("Path orientations", quat)
    return t, pos, quat


# ---- MarkerArray (footsteps, support polygons, ZMP) ----------------------------------------
def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def footsteps_marker_array(
    footprints: Sequence[np.ndarray],
    support_polygons: Sequence[np.ndarray] = (),
    zmp_xy: np.ndarray | None = None,
    frame_id: str = FRAME_ODOM,
    stamp: float = 0.0,
    reuse_zmp: tuple[MarkerArray, int] | None = None,
) -> MarkerArray:
    """Markers: footprints (closed LINE_STRIPs, namespace ``footprints``), support polygons
    (namespace ``support_polygons``) and the reference ZMP (LINE_STRIP, namespace ``zmp``).
    Each polygon is an (K, 2) array of vertices in ``odom``.  ``reuse_zmp = (markers, n)``: the
    ZMP strip's first n points are those of ``markers``' ZMP strip (as in
    :func:`arrays_to_joint_trajectory`)."""
    out = MarkerArray()
    markers: list[Marker] = [Marker(action=Marker.DELETEALL)]

    def strip(ns: str, idx: int, pts: np.ndarray, color: ColorRGBA, width: float, closed: bool,
              head: Sequence[Point] = ()) -> Marker:
        m = Marker()
        m.header = header(stamp, frame_id)
        m.ns, m.id, m.type, m.action = ns, idx, Marker.LINE_STRIP, Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = width
        m.color = color
        seq = list(pts[len(head):]) + ([pts[0]] if closed and len(pts) else [])
        m.points = [*head, *(Point(x=float(p[0]), y=float(p[1]), z=0.001) for p in seq)]
        return m

    for i, fp in enumerate(footprints):
        markers.append(strip("footprints", i, np.asarray(fp), _color(0.1, 0.4, 0.9), 0.005, True))
    for i, poly in enumerate(support_polygons):
        markers.append(strip("support_polygons", i, np.asarray(poly), _color(0.9, 0.5, 0.1, 0.6), 0.003, True))
    if zmp_xy is not None and len(zmp_xy):
        head: Sequence[Point] = ()
        if reuse_zmp is not None:
            old = next((m for m in reuse_zmp[0].markers if m.ns == "zmp"), None)
            head = old.points[: min(reuse_zmp[1], len(zmp_xy))] if old is not None else ()
        markers.append(strip("zmp", 0, np.asarray(zmp_xy), _color(0.9, 0.1, 0.1), 0.004, False, head))
    out.markers = markers
    return out
