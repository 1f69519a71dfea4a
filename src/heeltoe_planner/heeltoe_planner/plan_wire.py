"""The planner's plan topics as serialized CDR bytes, built with numpy (issue #14 replan latency).

Building a plan's messages as rclpy objects costs a Python object per trajectory point, pose,
header and stamp (~2 x 2000 of each for a continued plan) and rclpy then serializes them one by
one again: 70-300 ms per plan update inside the loaded node, most of the command-to-publish
latency.  :func:`heeltoe_planner.plan_topics.plan_payloads` writes the same messages' CDR encoding (XCDR1 little endian, as
``rclpy.serialization.serialize_message`` gives it) straight from the plan's arrays:

* the joint trajectory (``trajectory_msgs/JointTrajectory``) and the two paths
  (``nav_msgs/Path``): header and sequence length by a small writer (:class:`_Cdr`), the
  sequence's elements as one numpy structured array each (every element starts 8-byte aligned
  after the first, so one record layout with a fixed stride holds them all: :func:`_records`);
* the footstep markers (``visualization_msgs/MarkerArray``, a few dozen LINE_STRIPs and the ZMP
  strip of one point per sample): written field by field (:class:`_Cdr`, :func:`_marker`), the
  points as float64 arrays.

The bytes decode to exactly the messages ``plan_messages(...)`` builds (unit-tested against
rclpy's own serializer, whose buffers differ only in uninitialised padding and trailing bytes); a
publisher takes them as they are (``Publisher.publish(bytes)``), subscribers see the same
messages.  ROS-free: numpy and :mod:`struct` only (the tests check the bytes with rclpy)."""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import FRAME_ODOM, JOINT_NAMES

ENCAPSULATION = 4  # bytes of the CDR encapsulation header before the payload


def _durations(t: np.ndarray) -> np.ndarray:
    """(N, 2) (sec, nanosec) of each time [s], rounded to the nanosecond as the messages do."""
    ns = np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)  # = int(round(v * 1e9)): both half-even
    return np.column_stack([ns // 1_000_000_000, ns % 1_000_000_000])


def _string(s: str) -> bytes:
    b = s.encode() + b"\0"
    return np.uint32(len(b)).tobytes() + b


def _pad(offset: int, align: int) -> int:
    return (-offset) % align


def _records(fields: Sequence[tuple[str, Any]], start: int) -> tuple[np.dtype, int]:
    """The numpy record layout of one sequence element whose payload offset is ``start``:
    ``fields`` are (kind, value) with kind ``u4`` / ``i4`` (a 4-byte integer field), ``str`` (a
    constant string: length and bytes, ``value`` the text), ``f8`` (``value`` float64s) or
    ``f8seq`` (a float64 sequence of ``value`` elements: its length, then the aligned doubles).
    Returns (dtype with the fields' offsets, the element's size)."""
    layout: list[tuple[str, Any, int]] = []  # (name, numpy format, offset in the element)
    o = start
    for i, (kind, value) in enumerate(fields):
        if kind in ("u4", "i4", "str"):
            o += _pad(o, 4)
            fmt: Any = "<" + kind if kind != "str" else f"V{len(_string(str(value)))}"
            layout.append((f"f{i}", fmt, o - start))
            o += 4 if kind != "str" else len(_string(str(value)))
        elif kind == "f8seq":
            o += _pad(o, 4)
            layout.append((f"n{i}", "<u4", o - start))
            o += 4
        elif kind != "f8":
            raise ValueError(f"field kind {kind!r}")
        if kind == "f8" or (kind == "f8seq" and int(value)):
            o += _pad(o, 8)
            layout.append((f"f{i}", ("<f8", (int(value),)), o - start))
            o += 8 * int(value)
    size = o - start
    names, formats, offsets = zip(*layout)
    return np.dtype({"names": list(names), "formats": list(formats), "offsets": list(offsets), "itemsize": size}), size


def _fill(fields: Sequence[tuple[str, Any]], columns: Sequence[np.ndarray | None], start: int) -> bytes:
    """The bytes of len(columns[0]) elements from payload offset ``start`` on: ``columns[i]``
    holds field i's values per element (None for a constant string); the first element gets its
    own layout when ``start`` is not 8-aligned, the rest share one (their stride a multiple of 8)."""
    n = next(len(c) for c in columns if c is not None)
    out = bytearray()
    o, i = start, 0
    while i < n:
        dtype, size = _records(fields, o)
        k = n - i if (size % 8 == 0 and o % 8 == 0) else 1
        rec = np.zeros(k, dtype=dtype)
        for j, ((kind, value), col) in enumerate(zip(fields, columns)):
            if kind == "str":
                rec[f"f{j}"] = np.void(_string(str(value)))
            elif kind == "f8seq":
                rec[f"n{j}"] = int(value)
                if int(value):
                    rec[f"f{j}"] = col[i : i + k]  # type: ignore[index]
            else:
                rec[f"f{j}"] = col[i : i + k]  # type: ignore[index]
        out += rec.tobytes()
        o += k * size
        i += k
    return bytes(out)


class _Cdr:
    """A little-endian CDR payload writer (alignment relative to the payload start)."""

    def __init__(self) -> None:
        self.buf = bytearray(b"\x00\x01\x00\x00")  # the encapsulation header: CDR little endian

    def _align(self, n: int) -> None:
        self.buf += bytes(_pad(len(self.buf) - ENCAPSULATION, n))

    def u32(self, *values: int) -> None:
        self._align(4)
        self.buf += struct.pack(f"<{len(values)}I", *values)

    def i32(self, *values: int) -> None:
        self._align(4)
        self.buf += struct.pack(f"<{len(values)}i", *values)

    def f64(self, values: np.ndarray | Sequence[float]) -> None:
        if len(values):
            self._align(8)
            if isinstance(values, np.ndarray):
                self.buf += np.ascontiguousarray(values, dtype="<f8").tobytes()
            else:
                self.buf += struct.pack(f"<{len(values)}d", *values)

    def f32(self, *values: float) -> None:
        self._align(4)
        self.buf += struct.pack(f"<{len(values)}f", *values)

    def string(self, s: str) -> None:
        self._align(4)
        self.buf += _string(s)

    def boolean(self, v: bool) -> None:
        self.buf += b"\x01" if v else b"\x00"


def _header(w: _Cdr, stamp_ns: int, frame_id: str) -> None:
    """A std_msgs/Header."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    w.i32(sec)
    w.u32(nsec)
    w.string(frame_id)


def joint_trajectory_payload(t: np.ndarray, q: np.ndarray, dq: np.ndarray, stamp_ns: int, frame_id: str,
                             names: Sequence[str] = JOINT_NAMES) -> bytes:
    """The CDR bytes of :func:`heeltoe_msgs_py.plan_messages.arrays_to_joint_trajectory` (with
    velocities) stamped ``stamp_ns``, frame_id ``frame_id``."""
    q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
    w = _Cdr()
    _header(w, stamp_ns, frame_id)
    w.u32(len(names))
    for name in names:
        w.string(name)
    d = _durations(t)
    w.u32(len(d))
    j = len(names)
    fields = (("f8seq", j), ("f8seq", j), ("f8seq", 0), ("f8seq", 0), ("i4", None), ("u4", None))
    return bytes(w.buf) + _fill(fields, (q, dq, None, None, d[:, 0], d[:, 1]), len(w.buf) - ENCAPSULATION)


def path_payload(t: np.ndarray, positions: np.ndarray, quat_xyzw: np.ndarray | None, stamp_ns: int,
                 frame_id: str = FRAME_ODOM) -> bytes:
    """The CDR bytes of :func:`heeltoe_msgs_py.plan_messages.arrays_to_path` stamped ``stamp_ns``."""
    p = np.asarray(positions, dtype=float)
    if p.shape[1] == 2:
        p = np.column_stack([p, np.zeros(len(p))])
    n = len(p)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)) if quat_xyzw is None else np.asarray(quat_xyzw, dtype=float)
    w = _Cdr()
    _header(w, stamp_ns, frame_id)
    w.u32(n)
    d = _durations(t)
    fields = (("i4", None), ("u4", None), ("str", frame_id), ("f8", 7))
    return bytes(w.buf) + _fill(fields, (d[:, 0], d[:, 1], None, np.column_stack([p, quat])), len(w.buf) - ENCAPSULATION)


LINE_STRIP, ADD, DELETEALL = 4, 0, 3  # visualization_msgs/Marker constants


def _marker(w: _Cdr, frame_id: str, ns: str, idx: int, kind: int, action: int, width: float,
            color: Sequence[float], points: np.ndarray) -> None:
    """One visualization_msgs/Marker (Jazzy's fields, in order) with header stamp 0, the
    identity pose, scale (width, 0, 0), ``points`` (K, 3) and every later field empty."""
    w.i32(0)
    w.u32(0)
    w.string(frame_id)
    w.string(ns)
    w.i32(idx, kind, action)
    w.f64((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))  # pose: position, orientation (x, y, z, w)
    w.f64((width, 0.0, 0.0))  # scale
    w.f32(*color)
    w.i32(0)
    w.u32(0)  # lifetime
    w.boolean(False)  # frame_locked
    w.u32(len(points))
    w.f64(points)
    w.u32(0)  # colors
    w.string("")  # texture_resource
    w.i32(0)
    w.u32(0)
    w.string("")
    w.string("")
    w.u32(0)  # texture: header, format, data
    w.u32(0)  # uv_coordinates
    w.string("")  # text
    w.string("")  # mesh_resource
    w.string("")
    w.u32(0)  # mesh_file: filename, data
    w.boolean(False)  # mesh_use_embedded_materials


def _strip_points(pts: np.ndarray, closed: bool) -> np.ndarray:
    xy = np.asarray(pts, dtype=float)[:, :2]
    if closed and len(xy):
        xy = np.vstack([xy, xy[:1]])
    return np.column_stack([xy, np.full(len(xy), 0.001)])


def markers_payload(footprints: Sequence[np.ndarray], support_polygons: Sequence[np.ndarray] = (),
                    zmp_xy: np.ndarray | None = None, frame_id: str = FRAME_ODOM) -> bytes:
    """The CDR bytes of :func:`heeltoe_msgs_py.plan_messages.footsteps_marker_array` ``(footprints,
    support_polygons, zmp_xy, frame_id)`` (stamp 0): a DELETEALL marker, then the footprints,
    the support polygons and the ZMP as LINE_STRIPs (the same colours and widths)."""
    w = _Cdr()
    strips = [("footprints", i, np.asarray(fp), (0.1, 0.4, 0.9, 1.0), 0.005, True) for i, fp in enumerate(footprints)]
    strips += [("support_polygons", i, np.asarray(p), (0.9, 0.5, 0.1, 0.6), 0.003, True)
               for i, p in enumerate(support_polygons)]
    if zmp_xy is not None and len(zmp_xy):
        strips.append(("zmp", 0, np.asarray(zmp_xy), (0.9, 0.1, 0.1, 1.0), 0.004, False))
    w.u32(1 + len(strips))
    _marker(w, "", "", 0, 0, DELETEALL, 0.0, (0.0, 0.0, 0.0, 0.0), np.zeros((0, 3)))
    for ns, idx, pts, color, width, closed in strips:
        _marker(w, frame_id, ns, idx, LINE_STRIP, ADD, width, color, _strip_points(pts, closed))
    return bytes(w.buf)


__all__ = ["joint_trajectory_payload", "markers_payload", "path_payload"]
