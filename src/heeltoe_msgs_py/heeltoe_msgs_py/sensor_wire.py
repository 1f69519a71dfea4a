"""The lockstep topics as CDR bytes: the sim's six observation messages and the controller's
commands written from arrays, the five sensor messages read back to samples (issue #13 speed).

rclpy message objects cost 20-60 us per message in Python (build, convert to C and back, read
field by field); the lockstep loop publishes ``bytes`` (``Publisher.publish(bytes)``) and reads
them (a ``raw=True`` subscription) instead, as :mod:`heeltoe_planner.plan_wire` does.

Layout: XCDR1 little endian with the 4-byte encapsulation header ``00 01 00 00`` -- what
``rclpy.serialization.serialize_message`` writes (rmw_fastrtps / Fast-CDR): integers aligned to
their size, float64 to 8, all relative to the payload start (after the header); a string is a
uint32 length counting its NUL, the UTF-8 bytes and the NUL; a sequence is a uint32 count and the
elements (an empty float64 sequence adds no alignment).  Padding is written as zeros (rclpy's
serializer leaves it uninitialised and appends a few bytes after the payload; a reader ignores
both).

* Encoders (``*_payload``) give bytes that decode to exactly the messages the
  :mod:`heeltoe_msgs_py.conversions` functions build (same float64 values, same strings, stamps
  rounded as ``conversions.sec_to_stamp``).  The constant parts (frame strings, joint names,
  counts, zero covariances) are precomputed per layout.
* Decoders (``*_from``) return what the ``conversions.*_to_arrays`` functions return, through the
  same checks (:mod:`heeltoe_msgs_py.samples`, the same :class:`MessageError` texts), plus the
  header stamp as ``(sec, nanosec)`` ints; truncated or garbage bytes raise :class:`MessageError`
  naming the field.  A JointState whose names are exactly ``expected`` in order (the name block's
  bytes equal a precomputed one) skips the name parsing and reordering.

ROS-free: numpy and :mod:`struct` only (the tests check the bytes with rclpy's serializer)."""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import FRAME_BASE, FRAME_ODOM, JOINT_NAMES
from heeltoe_msgs_py.samples import (
    ImuSample,
    JointSample,
    OdomSample,
    WrenchSample,
    check_finite,
    check_unit_quat,
    joint_sample,
)
from heeltoe_msgs_py.types import MessageError

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR little endian, no options
_E = len(ENCAPSULATION)  # payload offset 0 is byte _E of the buffer
_HEAD = struct.Struct("<4siI")  # encapsulation, header stamp (sec int32, nanosec uint32)
_U32 = struct.Struct("<I")
_STAMP_LEN = struct.Struct("<iII")  # a header: sec, nanosec, frame_id length
_INT32 = (-(2**31), 2**31)
_COV = 9 * 8  # bytes of a zero 3x3 covariance (Imu)
_COV6 = 36 * 8  # ... of a 6x6 one (Odometry)
_CACHE_MAX = 256  # layouts kept (per frame_id / lengths); cleared when full


def _cdr_string(s: str) -> bytes:
    """A CDR string; as rclpy passes strings to C, a NUL ends it."""
    b = s.encode().split(b"\0", 1)[0] + b"\0"
    return _U32.pack(len(b)) + b


class _Layout:
    """The constant bytes of one message, split at its float64 "holes": ``parts[0]``, hole 0,
    ``parts[1]``, hole 1, ...  Offsets are payload offsets (``o`` starts after the 8-byte stamp)."""

    def __init__(self, o: int = 8) -> None:
        self.parts: list[bytes] = []
        self._cur = bytearray()
        self.o = o

    def raw(self, b: bytes) -> _Layout:
        self._cur += b
        self.o += len(b)
        return self

    def align(self, n: int) -> _Layout:
        return self.raw(bytes((-self.o) % n))

    def string(self, s: str) -> _Layout:
        return self.align(4).raw(_cdr_string(s))

    def hole(self, n: int) -> _Layout:
        """n float64s filled per message (an empty one adds no alignment, as Fast-CDR)."""
        if n:
            self.align(8)
            self.parts.append(bytes(self._cur))
            self._cur = bytearray()
            self.o += 8 * n
        return self

    def seq(self, n: int) -> _Layout:
        return self.align(4).raw(_U32.pack(n)).hole(n)

    def done(self) -> list[bytes]:
        return [*self.parts, bytes(self._cur)]


def _stamp_of(t: float) -> tuple[int, int]:
    """(sec, nanosec) of ``t`` [s] as ``conversions.sec_to_stamp`` rounds it."""
    if not -1e10 < t < 1e10:  # (rclpy: OverflowError / AssertionError)
        raise MessageError(f"time {t} is not finite" if not math.isfinite(t)
                           else f"time {t} is outside builtin_interfaces/Time (int32 sec)")
    return _check_stamp(*divmod(int(round(t * 1e9)), 1_000_000_000))


def _check_stamp(sec: int, nanosec: int) -> tuple[int, int]:
    if not (_INT32[0] <= sec < _INT32[1] and 0 <= nanosec < 2**32):
        raise MessageError(f"stamp ({sec}, {nanosec}) is outside builtin_interfaces/Time (int32 sec, uint32 nanosec)")
    return sec, nanosec


def _head(sec: int, nanosec: int) -> bytes:
    return _HEAD.pack(ENCAPSULATION, *_check_stamp(sec, nanosec))


_F8 = np.dtype("<f8")


def _f8(name: str, v: Any) -> np.ndarray:
    if type(v) is np.ndarray and v.dtype is _F8 and v.ndim == 1:
        return v  # the common case: a float64 vector already
    a = np.asarray(v, dtype=_F8)
    if a.ndim != 1:
        raise MessageError(f"{name} has shape {a.shape}, not (n,)")
    return a


_cache: dict[Any, Any] = {}


def _cached(key: Any, build: Any) -> Any:
    got = _cache.get(key)
    if got is None:
        if len(_cache) >= _CACHE_MAX:
            _cache.clear()
        got = _cache[key] = build()
    return got


# ---- encoders ------------------------------------------------------------------------------------
def _joint_layout(frame_id: str, names: tuple[str, ...], n: tuple[int, int, int]) -> list[bytes]:
    w = _Layout().string(frame_id).align(4).raw(_U32.pack(len(names)))
    for name in names:
        w.string(name)
    return w.seq(n[0]).seq(n[1]).seq(n[2]).done()


def _joint_state(head: bytes, frame_id: str, names: Sequence[str], arrays: Sequence[np.ndarray]) -> bytes:
    names = names if isinstance(names, tuple) else tuple(names)
    key = ("js", frame_id, names, arrays[0].size, arrays[1].size, arrays[2].size)
    parts = _cached(key, lambda: _joint_layout(frame_id, names, key[3:]))
    out = [head, parts[0]]
    k = 1
    for a in arrays:
        if a.size:
            out += (a.tobytes(), parts[k])
            k += 1
    return b"".join(out)


_EMPTY = np.zeros(0)


def _joint_arrays(position: Any, velocity: Any, effort: Any, names: Sequence[str]) -> tuple[np.ndarray, ...]:
    """The float64 arrays of ``conversions.arrays_to_joint_state`` (None: empty; position's length checked)."""
    pos = _f8("JointState.position", position)
    if pos.size != len(names):
        raise MessageError(f"{len(names)} names but {pos.size} positions")
    vel = _EMPTY if velocity is None else _f8("JointState.velocity", velocity)
    eff = _EMPTY if effort is None else _f8("JointState.effort", effort)
    return pos, vel, eff


def joint_state_payload(t: float, position: Any, velocity: Any = None, effort: Any = None,
                        names: Sequence[str] = JOINT_NAMES, frame_id: str = "") -> bytes:
    """The bytes of ``conversions.arrays_to_joint_state(t, position, velocity, effort, names)``
    with ``header.frame_id = frame_id`` (velocity / effort None: empty)."""
    return _joint_state(_head(*_stamp_of(t)), frame_id, names, _joint_arrays(position, velocity, effort, names))


def joint_command_payload(sec: int, nanosec: int, frame_id: str, position: np.ndarray, velocity: np.ndarray,
                          names: Sequence[str] = JOINT_NAMES) -> bytes:
    """The bytes of ``conversions.joint_command_message(Time(sec, nanosec), frame_id, position, velocity, names)``."""
    pos, vel = _f8("position", position), _f8("velocity", velocity)
    return _joint_state(_head(sec, nanosec), frame_id, names, (pos, vel, _EMPTY))


def _fixed(kind: str, frame_id: str, fmt: str, child: str | None = None) -> tuple[struct.Struct, bytes]:
    """A message of header (``frame_id``), optional ``child`` string and the float64s / zero pads
    ``fmt``: one Struct taking (encapsulation, sec, nanosec, the constant middle bytes, values)."""
    def build() -> tuple[struct.Struct, bytes]:
        w = _Layout().string(frame_id)
        if child is not None:
            w.string(child)
        mid = w.hole(1).done()[0]
        return struct.Struct(f"<4siI{len(mid)}s{fmt}"), mid
    return _cached((kind, frame_id, child), build)


_WRENCH_FMT = "6d"
_POINT_FMT = "3d"
_IMU_FMT = f"4d{_COV}x3d{_COV}x3d{_COV}x"
_ODOM_FMT = f"3d4d{_COV6}x3d3d{_COV6}x"


def _pack(kind: str, fmt: str, frame_id: str, sec: int, nanosec: int, values: Sequence[float],
          child: str | None = None) -> bytes:
    s, mid = _fixed(kind, frame_id, fmt, child)
    try:
        return s.pack(ENCAPSULATION, sec, nanosec, mid, *values)
    except struct.error as e:
        raise MessageError(f"{kind} values: {e}") from None


def _floats(name: str, v: Any, n: int) -> list[float]:
    vals = v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]
    if len(vals) != n:
        raise MessageError(f"{name} has {len(vals)} values, not {n}")
    return vals


def _wrench(st: tuple[int, int], force: Any, torque: Any, frame_id: str) -> bytes:
    vals = _floats("WrenchStamped.force", force, 3) + _floats("WrenchStamped.torque", torque, 3)
    return _pack("WrenchStamped", _WRENCH_FMT, frame_id, *st, vals)


def _imu(st: tuple[int, int], orientation_xyzw: Any, angular_velocity: Any, linear_acceleration: Any, frame_id: str) -> bytes:
    vals = (_floats("Imu.orientation", orientation_xyzw, 4) + _floats("Imu.angular_velocity", angular_velocity, 3)
            + _floats("Imu.linear_acceleration", linear_acceleration, 3))
    return _pack("Imu", _IMU_FMT, frame_id, *st, vals)


def _odometry(st: tuple[int, int], position: Any, orientation_xyzw: Any, linear_velocity: Any, angular_velocity: Any) -> bytes:
    vals = (_floats("Odometry.position", position, 3) + _floats("Odometry.orientation", orientation_xyzw, 4)
            + _floats("Odometry.linear", linear_velocity, 3) + _floats("Odometry.angular", angular_velocity, 3))
    return _pack("Odometry", _ODOM_FMT, FRAME_ODOM, *st, vals, child=FRAME_BASE)


def wrench_payload(t: float, force: Any, torque: Any, frame_id: str) -> bytes:
    """The bytes of ``conversions.arrays_to_wrench(t, force, torque, frame_id)``."""
    return _wrench(_stamp_of(t), force, torque, frame_id)


def imu_payload(t: float, orientation_xyzw: Any, angular_velocity: Any, linear_acceleration: Any,
                frame_id: str = FRAME_BASE) -> bytes:
    """The bytes of ``conversions.arrays_to_imu(t, ...)`` (covariances zero)."""
    return _imu(_stamp_of(t), orientation_xyzw, angular_velocity, linear_acceleration, frame_id)


def odometry_payload(t: float, position: Any, orientation_xyzw: Any, linear_velocity: Any, angular_velocity: Any) -> bytes:
    """The bytes of ``conversions.arrays_to_odometry(t, ...)``: odom -> base_link, covariances zero."""
    return _odometry(_stamp_of(t), position, orientation_xyzw, linear_velocity, angular_velocity)


def point_stamped_payload(t: float, xyz: Any, frame_id: str = FRAME_ODOM) -> bytes:
    """The bytes of ``conversions.point_stamped(t, xyz, frame_id)`` (2 values: z = 0)."""
    vals = xyz.tolist() if isinstance(xyz, np.ndarray) else [float(x) for x in xyz]
    if len(vals) < 2:
        raise MessageError(f"PointStamped needs 2 or 3 values, got {len(vals)}")
    return _pack("PointStamped", _POINT_FMT, frame_id, *_stamp_of(t), [vals[0], vals[1], vals[2] if len(vals) > 2 else 0.0])


def observation_payloads(obs: Any, sec: int, nanosec: int, episode: str, ft_frames: Sequence[str]) -> list[bytes]:
    """The six messages of ``conversions.observation_messages(obs, Time(sec, nanosec), episode,
    ft_frames)`` in its order: /clock (``(sec, nanosec)``), odometry, IMU, left and right wrench,
    /joint_states (frame_id ``episode``); all but /clock stamped ``obs.t``."""
    st = _stamp_of(obs.t)
    return [
        _head(sec, nanosec),  # rosgraph_msgs/Clock: the stamp alone
        _odometry(st, obs.base_position, obs.base_orientation, obs.base_linear_velocity, obs.base_angular_velocity),
        _imu(st, obs.imu_orientation, obs.imu_angular_velocity, obs.imu_linear_acceleration, FRAME_BASE),
        _wrench(st, obs.wrench_l.force, obs.wrench_l.torque, ft_frames[0]),
        _wrench(st, obs.wrench_r.force, obs.wrench_r.torque, ft_frames[1]),
        _joint_state(_head(*st), episode, JOINT_NAMES, _joint_arrays(obs.q, obs.dq, obs.tau, JOINT_NAMES)),
    ]


# ---- decoders ------------------------------------------------------------------------------------
def _short(what: str, i: int, n: int, data: bytes) -> MessageError:
    return MessageError(f"{what}: needs bytes {i}..{i + n} but the message has {len(data)} (truncated)")


def _string_at(data: bytes, i: int, what: str) -> tuple[str, int]:
    """The CDR string whose length is at (4-aligned) index ``i``; (text, index after it)."""
    i += (-i) % 4
    if i + 4 > len(data):
        raise _short(what, i, 4, data)
    n = _U32.unpack_from(data, i)[0]
    i += 4
    if i + n > len(data):
        raise _short(what, i, n, data)
    if n == 0:  # Fast-CDR reads a zero length as ""
        return "", i
    if data[i + n - 1] != 0:
        raise MessageError(f"{what} (length {n}) is not NUL-terminated")
    raw = data[i : i + n - 1]
    if b"\0" in raw:  # read as a C string (rclpy)
        raw = raw[: raw.index(b"\0")]
    try:
        return raw.decode(), i + n
    except UnicodeDecodeError as e:
        raise MessageError(f"{what} is not UTF-8: {e}") from None


def _header(data: Any, kind: str) -> tuple[bytes, int, int, str, int]:
    """(data as bytes, sec, nanosec, frame_id, index after the header) of a message starting with a std_msgs/Header."""
    if type(data) is not bytes:
        data = bytes(data)
    if len(data) < _E + 12:
        raise _short(f"{kind} header", 0, _E + 12, data)
    if data[0] != 0 or data[1] != 1:
        raise MessageError(f"{kind}: encapsulation {data[:4].hex()} is not CDR little endian (0001....)")
    sec, nanosec, n = _STAMP_LEN.unpack_from(data, _E)
    end = _E + 12 + n
    if 0 < n and end <= len(data) and data[end - 1] == 0:  # the common case: a NUL-terminated frame_id
        raw = data[_E + 12 : end - 1]
        if b"\0" not in raw:
            try:
                return data, sec, nanosec, raw.decode(), end
            except UnicodeDecodeError:
                pass
    frame, i = _string_at(data, _E + 8, f"{kind}.header.frame_id")
    return data, sec, nanosec, frame, i


def _sequence(data: bytes, i: int, what: str) -> tuple[np.ndarray, int]:
    """A float64 sequence from index ``i``: its elements (a read-only view) and the index after."""
    i += (-i) % 4
    if i + 4 > len(data):
        raise _short(f"{what} length", i, 4, data)
    n = _U32.unpack_from(data, i)[0]
    if n == 0:
        return _EMPTY, i + 4
    i += 4 + (-(i + 4 - _E)) % 8
    if i + 8 * n > len(data):
        raise _short(what, i, 8 * n, data)
    return np.frombuffer(data, "<f8", n, i), i + 8 * n


def _name_strings(expected: tuple[str, ...]) -> list[bytes]:
    got: list[bytes] = _cached(("strings", expected), lambda: [_cdr_string(s) for s in expected])
    return got


def _names_block(expected: tuple[str, ...]) -> bytes | None:
    """The bytes of a name sequence equal to ``expected`` (from a 4-aligned index, each string
    padded to 4 with zeros), None when ``expected`` repeats a name (no fast path)."""
    if len(set(expected)) != len(expected):
        return None
    return _U32.pack(len(expected)) + b"".join(s + bytes((-len(s)) % 4) for s in _name_strings(expected))


def _names_in_order(data: bytes, i: int, expected: tuple[str, ...]) -> int | None:
    """The index after a name sequence equal to ``expected`` whatever its padding bytes, else None."""
    if not data.startswith(_U32.pack(len(expected)), i):
        return None
    i += 4
    for s in _name_strings(expected):
        i += (-i) % 4
        if not data.startswith(s, i):
            return None
        i += len(s)
    return i


def _names(data: bytes, i: int) -> tuple[list[str], int]:
    i += (-i) % 4
    if i + 4 > len(data):
        raise _short("JointState.name length", i, 4, data)
    n = _U32.unpack_from(data, i)[0]
    if i + 4 + 4 * n > len(data):
        raise _short(f"JointState.name ({n} strings)", i + 4, 4 * n, data)
    names, i = [], i + 4
    for k in range(n):
        name, i = _string_at(data, i, f"JointState.name[{k}]")
        names.append(name)
    return names, i


def _standard(data: bytes, i: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The common layout after the names: n positions, n velocities and n efforts (one float64
    run: each count and its padding fill the 8 bytes between two arrays), copied; None otherwise."""
    i += (-i) % 4
    first = i + 4 + (-(i + 4 - _E)) % 8
    end = first + 8 * (3 * n + 2)
    if not n or end > len(data) or _U32.unpack_from(data, i)[0] != n or _U32.unpack_from(data, first + 8 * n)[0] != n \
            or _U32.unpack_from(data, first + 8 * (2 * n + 1))[0] != n:
        return None
    a = np.frombuffer(data, "<f8", 3 * n + 2, first).copy()
    a[n] = a[2 * n + 1] = 0.0  # the counts and their padding
    if not _finite_sum(a.tolist()):
        return None
    return a[:n], a[n + 1 : 2 * n + 1], a[2 * n + 2 :]


def _finite_sum(values: Sequence[float]) -> bool:
    """True only if every value is finite (a NaN or inf makes the sum NaN or inf; an overflowing
    sum of finite values is a false alarm the exact checks then clear).  Python floats: no numpy warnings."""
    s = sum(values)
    return s - s == 0.0


def joint_state_from(data: Any, expected: Sequence[str] = JOINT_NAMES,
                     require_velocity: bool = False) -> tuple[JointSample, tuple[int, int], str]:
    """``conversions.joint_state_to_arrays`` of a serialized JointState, its stamp and frame_id."""
    data, sec, nanosec, frame, i = _header(data, "JointState")
    t = float(sec) + 1e-9 * float(nanosec)
    expected = expected if isinstance(expected, tuple) else tuple(expected)
    block = _cached(("names", expected), lambda: _names_block(expected))
    i += (-i) % 4
    in_order = block is not None and data.startswith(block, i)  # the names are ``expected``, in order (zero padding)
    if in_order:
        names, i = list(expected), i + len(block)
    else:  # padding not zeroed (rclpy's serializer leaves it as it was), or other names
        after = _names_in_order(data, i, expected) if block is not None else None
        in_order = after is not None
        names, i = (list(expected), after) if after is not None else _names(data, i)
    if in_order:
        arrays = _standard(data, i, len(expected))
        if arrays is not None:
            return JointSample(t, *arrays), (sec, nanosec), frame
    pos, i = _sequence(data, i, "JointState.position")
    vel, i = _sequence(data, i, "JointState.velocity")
    eff, _ = _sequence(data, i, "JointState.effort")
    return joint_sample(t, names, pos, vel, eff, expected, require_velocity), (sec, nanosec), frame


def _fields(data: bytes, i: int, what: str, fmt: struct.Struct, n: int, quat: int | None = None) -> tuple[np.ndarray, bool]:
    """The float64s ``fmt`` picks (8-aligned from ``i``; the skipped covariances not read) as one
    array, and whether all are finite and (``quat``: index of a quaternion) its norm clearly within
    1e-3 of 1 (else the exact checks of :mod:`heeltoe_msgs_py.samples` decide)."""
    i += (-(i - _E)) % 8
    if i + n > len(data):
        raise _short(what, i, n, data)
    vals = fmt.unpack_from(data, i)
    ok = _finite_sum(vals)
    if ok and quat is not None:
        x, y, z, w = vals[quat : quat + 4]
        ok = abs(math.sqrt(x * x + y * y + z * z + w * w) - 1.0) < 1e-3 - 1e-12  # the limit: np.linalg.norm decides
    return np.array(vals), ok


def wrench_from(data: Any, expected_frame: str | None = None) -> tuple[WrenchSample, tuple[int, int]]:
    """``conversions.wrench_to_arrays`` of a serialized WrenchStamped, and its stamp."""
    data, sec, nanosec, frame, i = _header(data, "WrenchStamped")
    v, ok = _fields(data, i, "WrenchStamped.wrench", _WRENCH_PICK, 48)
    if expected_frame is not None and frame != expected_frame:
        raise MessageError(f"WrenchStamped frame_id '{frame}' is not '{expected_frame}'")
    f, tq = v[:3], v[3:]
    if not ok:
        check_finite("WrenchStamped.force", f)
        check_finite("WrenchStamped.torque", tq)
    return WrenchSample(float(sec) + 1e-9 * float(nanosec), frame, f, tq), (sec, nanosec)


_WRENCH_PICK = struct.Struct("<6d")
_IMU_PICK = struct.Struct(f"<4d{_COV}x3d{_COV}x3d")  # orientation, angular velocity, linear acceleration
_ODOM_PICK = struct.Struct(f"<7d{_COV6}x6d")  # pose (position, orientation), twist (linear, angular)


def imu_from(data: Any) -> tuple[ImuSample, tuple[int, int]]:
    """``conversions.imu_to_arrays`` of a serialized Imu (covariances not read), and its stamp."""
    data, sec, nanosec, _, i = _header(data, "Imu")
    v, ok = _fields(data, i, "Imu fields", _IMU_PICK, 37 * 8, quat=0)
    q, w, a = v[:4], v[4:7], v[7:]
    if not ok:
        check_unit_quat("Imu.orientation", q)
        check_finite("Imu.angular_velocity", w)
        check_finite("Imu.linear_acceleration", a)
    return ImuSample(float(sec) + 1e-9 * float(nanosec), q, w, a), (sec, nanosec)


def odometry_from(data: Any) -> tuple[OdomSample, tuple[int, int]]:
    """``conversions.odometry_to_arrays`` of a serialized Odometry (covariances and child_frame_id
    not checked), and its stamp."""
    data, sec, nanosec, _, i = _header(data, "Odometry")
    _, i = _string_at(data, i, "Odometry.child_frame_id")
    v, ok = _fields(data, i, "Odometry fields", _ODOM_PICK, 85 * 8, quat=3)
    p, q, lin, ang = v[:3], v[3:7], v[7:10], v[10:]
    if not ok:
        check_finite("Odometry.position", p)
        check_unit_quat("Odometry.orientation", q)
        check_finite("Odometry.linear", lin)
        check_finite("Odometry.angular", ang)
    return OdomSample(float(sec) + 1e-9 * float(nanosec), p, q, lin, ang), (sec, nanosec)


__all__ = [
    "ENCAPSULATION", "imu_from", "imu_payload", "joint_command_payload", "joint_state_from", "joint_state_payload",
    "observation_payloads", "odometry_from", "odometry_payload", "point_stamped_payload", "wrench_from", "wrench_payload",
]
