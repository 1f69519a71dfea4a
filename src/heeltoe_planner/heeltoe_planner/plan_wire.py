"""The planner's plan topics as serialized CDR bytes, built with numpy (issue #14 replan latency).

Building a plan's messages as rclpy objects costs a Python object per trajectory point, pose,
header and stamp (~2 x 2000 of each for a continued plan) and rclpy then serializes them one by
one again: 70-300 ms per plan update inside the loaded node, most of the command-to-publish
latency.  :func:`plan_payloads` writes the same messages' CDR encoding (XCDR1 little endian, as
``rclpy.serialization.serialize_message`` gives it) straight from the plan's arrays:

* the joint trajectory (``trajectory_msgs/JointTrajectory``) and the two paths
  (``nav_msgs/Path``): their header and sequence length are serialized by rclpy from a message
  with an *empty* sequence (the small part), the sequence's elements are one numpy structured
  array each (every element starts 8-byte aligned after the first, so one record layout with a
  fixed stride holds them all: :func:`_records`);
* the footstep markers: as before (:func:`heeltoe_planner.plan_topics.plan_messages`), serialized
  by rclpy -- except the ZMP strip's points (one ``geometry_msgs/Point`` per sample), written as
  one float64 array into the serialized markers at the place a one-point strip shows.

The bytes are those of ``serialize_message(plan_messages(...))`` exactly (unit-tested); a
publisher takes them as they are (``Publisher.publish(bytes)``), subscribers see the same
messages.  Nothing here imports a message package at module level except through the functions
(the planner node and the tests call them)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import JOINT_NAMES
from heeltoe_msgs_py.conversions import FRAME_ODOM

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


def _with_sequence(empty: bytes, elements: bytes, n: int) -> bytes:
    """A serialized message whose last field is a sequence, serialized with 0 elements
    (``empty``), with its length set to ``n`` and ``elements`` appended."""
    return empty[:-4] + np.uint32(n).tobytes() + elements


def joint_trajectory_payload(t: np.ndarray, q: np.ndarray, dq: np.ndarray, stamp_ns: int, frame_id: str,
                             names: Sequence[str] = JOINT_NAMES) -> bytes:
    """The CDR bytes of :func:`heeltoe_msgs_py.conversions.arrays_to_joint_trajectory` (with
    velocities) stamped ``stamp_ns``, frame_id ``frame_id``."""
    from rclpy.serialization import serialize_message
    from trajectory_msgs.msg import JointTrajectory

    q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
    msg = JointTrajectory(joint_names=list(names))
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    empty = serialize_message(msg)
    j = len(names)
    d = _durations(t)
    fields = (("f8seq", j), ("f8seq", j), ("f8seq", 0), ("f8seq", 0), ("i4", None), ("u4", None))
    body = _fill(fields, (q, dq, None, None, d[:, 0], d[:, 1]), len(empty) - ENCAPSULATION)
    return _with_sequence(empty, body, len(d))


def path_payload(t: np.ndarray, positions: np.ndarray, quat_xyzw: np.ndarray | None, stamp_ns: int,
                 frame_id: str = FRAME_ODOM) -> bytes:
    """The CDR bytes of :func:`heeltoe_msgs_py.conversions.arrays_to_path` stamped ``stamp_ns``."""
    from nav_msgs.msg import Path
    from rclpy.serialization import serialize_message

    p = np.asarray(positions, dtype=float)
    if p.shape[1] == 2:
        p = np.column_stack([p, np.zeros(len(p))])
    n = len(p)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)) if quat_xyzw is None else np.asarray(quat_xyzw, dtype=float)
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    empty = serialize_message(msg)
    d = _durations(t)
    fields = (("i4", None), ("u4", None), ("str", frame_id), ("f8", 7))
    body = _fill(fields, (d[:, 0], d[:, 1], None, np.column_stack([p, quat])), len(empty) - ENCAPSULATION)
    return _with_sequence(empty, body, n)


# the serialized bytes of a visualization_msgs/Marker after its ``points`` length when the fields
# after it are empty (colors, texture_resource, texture, uv_coordinates, text, mesh_resource,
# mesh_file, mesh_use_embedded_materials; only 4-byte alignment in them, so the same anywhere)
MARKER_TAIL = 73


def markers_payload(markers: Any, zmp_xy: np.ndarray) -> bytes:
    """The CDR bytes of ``markers`` (a MarkerArray whose last marker is the ZMP strip; its points
    and the fields after them are ignored, :data:`MARKER_TAIL`) with the strip's points (x, y,
    0.001) of ``zmp_xy``."""
    from rclpy.serialization import serialize_message

    strip = markers.markers[-1]
    points, strip.points = strip.points, []
    try:
        empty = serialize_message(markers)
    finally:
        strip.points = points
    at = len(empty) - MARKER_TAIL - 4  # the points' length field
    if at % 4 or empty[at : at + 4] != bytes(4):
        raise ValueError("the serialized markers do not end in a ZMP strip of the expected layout")
    xyz = np.column_stack([np.asarray(zmp_xy, dtype=float)[:, :2], np.full(len(zmp_xy), 0.001)])
    pad = _pad(at + 4 - ENCAPSULATION, 8) if len(xyz) else 0
    return empty[:at] + np.uint32(len(xyz)).tobytes() + bytes(pad) + xyz.tobytes() + empty[at + 4 :]


__all__ = ["joint_trajectory_payload", "markers_payload", "path_payload"]
