"""sensor_wire (issue #13 speed): the lockstep messages as CDR bytes.

The encoders' bytes decode (rclpy's own deserializer) to messages equal bit for bit (every float's
bits, every string) to the ones the conversions build; the decoders of rclpy-serialized messages
return what the conversions' ``*_to_arrays`` return -- the same arrays bit for bit, or the same
MessageError text -- for random valid and broken messages; truncated and garbage bytes raise
MessageError."""

from __future__ import annotations

import array
import math
import struct
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, WrenchStamped
from hypothesis import event, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py import sensor_wire as sw
from heeltoe_msgs_py.contract import JOINT_NAMES
from heeltoe_msgs_py.types import MessageError, Observation, Wrench

SPECIAL = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, -1.7976931348623157e308,
           1e-300, -123.456, 1e15]
real = st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.sampled_from(SPECIAL))
times = st.one_of(st.sampled_from([0.0, -0.0, 5e-10, 1.5e-9, 2.5e-9, 0.005, 1e-12, -1.0, 2_147_483_647.0, -2_147_483_648.0]),
                  st.floats(-2.1e9, 2.1e9, allow_nan=False))
# ROS strings end at a NUL on the wire (rclpy's serializer writes it as the end): none inside
frames = st.one_of(st.sampled_from(["", "e", "ep", "odo", "odom", "l_ankle", "3:12"]),
                   st.text(st.characters(blacklist_characters="\x00"), max_size=9))


def vec(n: int) -> st.SearchStrategy[np.ndarray]:
    """n floats for the encoders: any float, NaN and inf too (sent as they are, bit for bit)."""
    return st.lists(st.one_of(real, st.sampled_from([math.nan, math.inf, -math.inf])), min_size=n, max_size=n).map(np.array)


def unit_quat() -> st.SearchStrategy[np.ndarray]:
    return st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1).map(
        lambda v: np.array(v) / np.linalg.norm(v))


def flat(m: Any) -> Any:
    """A message as nested tuples, each float as its 8 bytes (so -0.0, NaN payloads, subnormals count)."""
    if hasattr(m, "get_fields_and_field_types"):
        return tuple((k, flat(getattr(m, k))) for k in m.get_fields_and_field_types())
    if isinstance(m, float):
        return struct.pack("<d", m)
    if isinstance(m, list | tuple | array.array | np.ndarray):
        return tuple(flat(x) for x in m)
    return m


def same(payload: bytes, msg: Any) -> None:
    """``payload`` is what ``msg`` puts on the wire (what a subscriber of either gets; a string ends at a NUL)."""
    got = deserialize_message(payload, type(msg))
    assert flat(got) == flat(deserialize_message(serialize_message(msg), type(msg)))
    if "\\x00" not in repr(msg):
        assert flat(got) == flat(msg)


def stamp(t: float) -> tuple[int, int]:
    s = cv.sec_to_stamp(t)
    return s.sec, s.nanosec


# ---- encoders -----------------------------------------------------------------------------------
observations = st.builds(
    Observation, times, vec(12), vec(12), vec(12), st.builds(Wrench, vec(3), vec(3)), st.builds(Wrench, vec(3), vec(3)),
    vec(4), vec(3), vec(3), vec(3), vec(4), vec(3), vec(3))


@settings(max_examples=100, deadline=None)
@given(observations, frames, frames, frames, st.integers(-(2**31), 2**31 - 1), st.integers(0, 2**32 - 1))
def test_the_observation_payloads_are_the_observation_messages(obs, episode, fl, fr, sec, nanosec) -> None:
    want = cv.observation_messages(obs, Time(sec=sec, nanosec=nanosec), episode, (fl, fr))
    got = sw.observation_payloads(obs, sec, nanosec, episode, (fl, fr))
    assert len(got) == len(want) == 6
    for payload, msg in zip(got, want):
        same(payload, msg)
    assert isinstance(want[0], Clock) and deserialize_message(got[5], JointState).header.frame_id == episode


@pytest.mark.parametrize("dq, tau", [(None, None), (np.arange(12.0), None), (None, np.ones(12)), (np.zeros(3), np.ones(13))])
def test_joint_states_without_velocities_or_efforts_follow_arrays_to_joint_state(dq, tau) -> None:
    """None: an empty sequence; other lengths are written as they are (arrays_to_joint_state checks positions only)."""
    rng = np.random.default_rng(1)
    obs = SimpleNamespace(**{**Observation(0.25, rng.normal(size=12), np.zeros(12), np.zeros(12), Wrench(np.ones(3), np.ones(3)),
                                           Wrench(np.ones(3), np.ones(3)), np.array([0, 0, 0, 1.0]), np.zeros(3),
                                           np.zeros(3), np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(3),
                                           np.zeros(3)).__dict__, "dq": dq, "tau": tau})
    want = cv.observation_messages(obs, cv.sec_to_stamp(0.25), "7", ("l_ankle", "r_ankle"))
    for payload, msg in zip(sw.observation_payloads(obs, *stamp(0.25), "7", ("l_ankle", "r_ankle")), want):
        same(payload, msg)
    same(sw.joint_state_payload(0.25, obs.q, dq, tau), cv.arrays_to_joint_state(0.25, obs.q, dq, tau))
    with pytest.raises(MessageError, match="12 names but 11 positions"):
        sw.joint_state_payload(0.25, obs.q[:11])


@settings(max_examples=100, deadline=None)
@given(times, vec(12), vec(12), frames)
def test_the_joint_command_payload_is_joint_command_message(t, q, dq, frame) -> None:
    sec, nanosec = stamp(t)
    same(sw.joint_command_payload(sec, nanosec, frame, q, dq), cv.joint_command_message(cv.sec_to_stamp(t), frame, q, dq))


@settings(max_examples=100, deadline=None)
@given(times, vec(3), vec(2), st.one_of(st.none(), frames))
def test_the_point_stamped_payload_is_point_stamped(t, xyz, xy, frame) -> None:
    kw = {} if frame is None else {"frame_id": frame}
    same(sw.point_stamped_payload(t, xyz, **kw), cv.point_stamped(t, xyz, **kw))
    same(sw.point_stamped_payload(t, tuple(xy), **kw), cv.point_stamped(t, tuple(xy), **kw))  # z = 0


@settings(max_examples=100, deadline=None)
@given(times, vec(3), vec(4), vec(3), vec(3), vec(3), frames)
def test_the_odometry_imu_and_wrench_payloads_are_the_conversions(t, p, q, v, w, a, frame) -> None:
    same(sw.odometry_payload(t, p, q, v, w), cv.arrays_to_odometry(t, p, q, v, w))
    same(sw.odometry_payload(t, list(p), tuple(q), v, w), cv.arrays_to_odometry(t, p, q, v, w))
    same(sw.imu_payload(t, q, w, a, frame), cv.arrays_to_imu(t, q, w, a, frame))
    same(sw.wrench_payload(t, v, w, frame), cv.arrays_to_wrench(t, v, w, frame))


def test_stamps_round_as_sec_to_stamp_and_bad_times_raise() -> None:
    for t in (0.0, 0.5e-9, 1.5e-9, 2.5e-9, 0.0049999999999, 123.456789012345, -0.3e-9, -1.0, 2_147_483_647.9999):
        same(sw.point_stamped_payload(t, (1.0, 2.0)), cv.point_stamped(t, (1.0, 2.0)))
    for t in (math.nan, math.inf, -math.inf):
        with pytest.raises(MessageError, match="not finite"):
            sw.wrench_payload(t, np.zeros(3), np.zeros(3), "l_ankle")
    for t in (2_147_483_648.0, -2_147_483_649.0, 1e300):  # rclpy refuses these stamps too (AssertionError)
        with pytest.raises(MessageError, match="int32"):
            sw.odometry_payload(t, np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(3), np.zeros(3))
    with pytest.raises(MessageError, match="int32"):
        sw.joint_command_payload(2**31, 0, "", np.zeros(12), np.zeros(12))
    with pytest.raises(MessageError, match="Imu.orientation has 3 values"):
        sw.imu_payload(0.0, np.zeros(3), np.zeros(3), np.zeros(3))


# ---- decoders -----------------------------------------------------------------------------------
BAD = [math.nan, math.inf, -math.inf]


def outcome(fn: Any, *args: Any) -> Any:
    """What a reader returns (each array's bytes, dtype and shape) or the MessageError text."""
    try:
        got = fn(*args)
    except MessageError as e:
        return "MessageError: " + str(e)
    sample = got[0] if isinstance(got, tuple) else got
    return tuple((k, (v.dtype.str, v.shape, v.tobytes()) if isinstance(v, np.ndarray) else v) for k, v in sample.__dict__.items())


@st.composite
def poisoned(draw: Any, n: int) -> np.ndarray:
    """n floats, now and then one NaN / inf."""
    v = np.array(draw(st.lists(real, min_size=n, max_size=n)), dtype=float)
    if n and draw(st.booleans()):
        v[draw(st.integers(0, n - 1))] = draw(st.sampled_from(BAD))
    return v


names = st.one_of(st.permutations(JOINT_NAMES), st.just(JOINT_NAMES),
                  st.lists(st.sampled_from(JOINT_NAMES + ("elbow",)), max_size=14))


@st.composite
def joint_states(draw: Any) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = draw(st.integers(-(2**31), 2**31 - 1)), draw(st.integers(0, 999_999_999))
    m.header.frame_id = draw(frames)
    m.name = list(draw(names))
    n = len(m.name)
    sizes = st.one_of(st.just(n), st.integers(0, 14))
    m.position = draw(poisoned(draw(sizes))).tolist()
    m.velocity = draw(poisoned(draw(st.one_of(st.just(n), st.just(0), sizes)))).tolist()
    m.effort = draw(poisoned(draw(st.one_of(st.just(n), st.just(0), sizes)))).tolist()
    return m


@settings(max_examples=400, deadline=None)
@given(joint_states(), st.booleans())
def test_joint_state_from_reads_what_joint_state_to_arrays_reads(msg, require_velocity) -> None:
    """Valid (any order, empty velocity/effort) or broken (NaN/inf, unknown/missing/duplicated
    names, short arrays, no velocity when required): the same arrays or the same error."""
    data = serialize_message(msg)
    want = outcome(cv.joint_state_to_arrays, msg, JOINT_NAMES, require_velocity)
    event(want.split(" ")[1] if isinstance(want, str) else "valid")
    assert outcome(sw.joint_state_from, data, JOINT_NAMES, require_velocity) == want
    assert outcome(sw.joint_state_from, sw_bytes(msg), JOINT_NAMES, require_velocity) == want
    if not isinstance(want, str):
        _, st_, frame = sw.joint_state_from(data, JOINT_NAMES, require_velocity)
        assert st_ == (msg.header.stamp.sec, msg.header.stamp.nanosec) and frame == msg.header.frame_id


def sw_bytes(msg: JointState) -> bytes:
    """The same JointState written by the encoder (zero padding, no trailing bytes: the fast path's input)."""
    arrays = tuple(np.array(v, dtype=float) for v in (msg.position, msg.velocity, msg.effort))
    return sw._joint_state(sw._head(msg.header.stamp.sec, msg.header.stamp.nanosec), msg.header.frame_id, msg.name, arrays)


def test_the_common_joint_state_takes_the_fast_path(monkeypatch) -> None:
    """Names exactly JOINT_NAMES in order, 12 of each: no name parsing, no reordering."""
    q = np.linspace(-1, 1, 12)
    data = sw.joint_state_payload(1.25, q, -q, 2 * q, frame_id="4")
    monkeypatch.setattr(sw, "joint_sample", None)  # the general path would fail
    js, st_, frame = sw.joint_state_from(data, require_velocity=True)
    assert (js.t, st_, frame) == (1.25, (1, 250_000_000), "4")
    np.testing.assert_array_equal(np.stack([js.position, js.velocity, js.effort]), np.stack([q, -q, 2 * q]))
    js.position[0] = 9.0  # the arrays are the sample's own (writable copies)
    rclpy_bytes = serialize_message(cv.arrays_to_joint_state(1.25, q, -q, 2 * q))  # padding not zeroed: names one by one
    np.testing.assert_array_equal(sw.joint_state_from(rclpy_bytes)[0].effort, 2 * q)
    with pytest.raises(TypeError):  # reordered names: the general path
        sw.joint_state_from(sw.joint_state_payload(1.25, q, -q, 2 * q, names=JOINT_NAMES[::-1]))


@st.composite
def wrenches(draw: Any) -> WrenchStamped:
    m = cv.arrays_to_wrench(0.0, draw(poisoned(3)), draw(poisoned(3)), draw(st.sampled_from(["l_ankle", "r_ankle", ""])))
    m.header.stamp.sec, m.header.stamp.nanosec = draw(st.integers(-(2**31), 2**31 - 1)), draw(st.integers(0, 2**32 - 1))
    return m


@settings(max_examples=200, deadline=None)
@given(wrenches(), st.sampled_from([None, "l_ankle", "r_ankle"]))
def test_wrench_from_reads_what_wrench_to_arrays_reads(msg, expected) -> None:
    want = outcome(cv.wrench_to_arrays, msg, expected)
    assert outcome(sw.wrench_from, serialize_message(msg), expected) == want
    if not isinstance(want, str):
        assert sw.wrench_from(serialize_message(msg), expected)[1] == (msg.header.stamp.sec, msg.header.stamp.nanosec)


@st.composite
def quats(draw: Any) -> np.ndarray:
    """Unit, near the 1e-3 norm limit on either side, far off, or poisoned."""
    q = draw(unit_quat())
    kind = draw(st.sampled_from(["unit", "edge", "off", "bad"]))
    if kind == "edge":
        q = q * (1.0 + draw(st.sampled_from([-1, 1])) * 1e-3 * (1.0 + draw(st.floats(-1e-9, 1e-9))))
    elif kind == "off":
        q = q * draw(st.floats(0.0, 3.0))
    elif kind == "bad":
        q[draw(st.integers(0, 3))] = draw(st.sampled_from(BAD))
    return q


@st.composite
def imus(draw: Any) -> Imu:
    m = cv.arrays_to_imu(draw(times), draw(quats()), draw(poisoned(3)), draw(poisoned(3)), draw(frames))
    m.orientation_covariance[draw(st.integers(0, 8))] = draw(st.sampled_from([math.nan, 1.0]))  # never read
    return m


@settings(max_examples=200, deadline=None)
@given(imus())
def test_imu_from_reads_what_imu_to_arrays_reads(msg) -> None:
    assert outcome(sw.imu_from, serialize_message(msg)) == outcome(cv.imu_to_arrays, msg)


@st.composite
def odometries(draw: Any) -> Odometry:
    m = cv.arrays_to_odometry(draw(times), draw(poisoned(3)), draw(quats()), draw(poisoned(3)), draw(poisoned(3)))
    m.child_frame_id = draw(frames)
    m.twist.covariance[draw(st.integers(0, 35))] = math.inf  # never read
    return m


@settings(max_examples=200, deadline=None)
@given(odometries())
def test_odometry_from_reads_what_odometry_to_arrays_reads(msg) -> None:
    assert outcome(sw.odometry_from, serialize_message(msg)) == outcome(cv.odometry_to_arrays, msg)


@pytest.mark.parametrize("words, mutate", [
    ("non-finite", lambda m: m.position.__setitem__(3, math.nan)),
    ("non-finite", lambda m: m.velocity.__setitem__(0, math.inf)),
    ("non-finite", lambda m: m.effort.__setitem__(11, -math.inf)),
    ("unknown", lambda m: m.name.__setitem__(0, "elbow")),
    ("duplicated", lambda m: m.name.__setitem__(0, m.name[1])),
    ("missing", lambda m: (m.name.pop(), m.position.pop(), m.velocity.pop(), m.effort.pop())),
    ("positions", lambda m: m.position.pop()),
    ("velocities", lambda m: m.velocity.pop()),
    ("efforts", lambda m: m.effort.append(1.0)),
    ("no velocities", lambda m: setattr(m, "velocity", [])),
])
def test_each_broken_joint_state_raises_the_conversions_error(words, mutate) -> None:
    msg = cv.arrays_to_joint_state(0.5, np.arange(12.0), np.ones(12), np.zeros(12))
    msg.name, msg.position, msg.velocity, msg.effort = list(msg.name), list(msg.position), list(msg.velocity), list(msg.effort)
    mutate(msg)
    with pytest.raises(MessageError, match=words) as want:
        cv.joint_state_to_arrays(msg, require_velocity=True)
    for data in (serialize_message(msg), sw_bytes(msg)):
        with pytest.raises(MessageError) as got:
            sw.joint_state_from(data, require_velocity=True)
        assert str(got.value) == str(want.value)


# ---- round trips, truncation, garbage -----------------------------------------------------------
def _payloads() -> list[tuple[str, bytes, Any]]:
    rng = np.random.default_rng(7)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    r = lambda n: rng.normal(size=n)  # noqa: E731
    obs = Observation(3.000_000_001, r(12), r(12), r(12), Wrench(r(3), r(3)), Wrench(r(3), r(3)), q, r(3), r(3), r(3), q, r(3),
                      r(3))
    out = sw.observation_payloads(obs, 3, 1, "12", ("l_ankle", "r_ankle"))
    return [("odometry", out[1], sw.odometry_from), ("imu", out[2], sw.imu_from),
            ("wrench", out[3], lambda b: sw.wrench_from(b, "l_ankle")), ("joint_state", out[5], sw.joint_state_from),
            ("command", sw.joint_command_payload(3, 1, "abc", obs.q, obs.dq), sw.joint_state_from),
            ("command, 2 names", sw.joint_command_payload(3, 1, "", obs.q[:2], obs.dq[:2], names=("a", "b")),
             lambda b: sw.joint_state_from(b, ("b", "a"), True))]


PAYLOADS = _payloads()


@pytest.mark.parametrize("name, payload, read", PAYLOADS, ids=lambda v: v if isinstance(v, str) else "")
def test_a_payload_cut_anywhere_raises_message_error(name, payload, read) -> None:
    read(payload)  # whole: valid
    for n in range(len(payload)):
        with pytest.raises(MessageError):
            read(payload[:n])


def test_the_encoders_and_decoders_round_trip() -> None:
    rng = np.random.default_rng(3)
    q = rng.normal(size=12)
    js, st_, frame = sw.joint_state_from(sw.joint_command_payload(17, 5, "9", q, -q), require_velocity=True)
    assert (js.t, st_, frame, js.effort) == (17.000000005, (17, 5), "9", None)
    np.testing.assert_array_equal(js.position, q)
    np.testing.assert_array_equal(js.velocity, -q)
    quat = np.array([0.0, math.sin(0.2), 0.0, math.cos(0.2)])
    for wrap in (bytes, bytearray, memoryview):  # what a raw subscription or a buffer holds
        w, _ = sw.wrench_from(wrap(sw.wrench_payload(2.5, q[:3], q[3:6], "r_ankle")), "r_ankle")
        assert (w.t, w.frame_id) == (2.5, "r_ankle") and np.array_equal(np.r_[w.force, w.torque], q[:6])
    imu, st_ = sw.imu_from(sw.imu_payload(-1.0, quat, q[:3], q[3:6]))
    assert st_ == (-1, 0) and np.array_equal(np.r_[imu.orientation_xyzw, imu.angular_velocity, imu.linear_acceleration],
                                             np.r_[quat, q[:6]])
    odom, st_ = sw.odometry_from(sw.odometry_payload(0.0, q[:3], quat, q[3:6], q[6:9]))
    assert st_ == (0, 0) and np.array_equal(np.r_[odom.position, odom.orientation_xyzw, odom.linear_velocity,
                                                  odom.angular_velocity], np.r_[q[:3], quat, q[3:9]])


def test_garbage_headers_and_strings_raise_message_error() -> None:
    good = sw.wrench_payload(1.0, np.zeros(3), np.zeros(3), "l_ankle")
    cases = {
        "not CDR little endian": b"\x00\x00" + good[2:],
        "not NUL-terminated": good[:16] + b"l_ankleX" + good[24:],
        "not UTF-8": good[:16] + b"\xff\xfeankle\x00" + good[24:],
        "truncated": good[:12] + struct.pack("<I", 2**32 - 1) + good[16:],
    }
    for words, data in cases.items():
        for read in (sw.wrench_from, sw.imu_from, sw.odometry_from, sw.joint_state_from):
            with pytest.raises(MessageError, match=words):
                read(data)
    huge = sw.joint_state_payload(0.0, np.zeros(12))[:20] + struct.pack("<I", 2**31)  # 2^31 names
    with pytest.raises(MessageError, match="JointState.name"):
        sw.joint_state_from(huge + bytes(64))


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400), st.sampled_from([b"", b"\x00\x01\x00\x00"]))
def test_random_bytes_raise_message_error_or_decode(data, prefix) -> None:
    for read in (sw.wrench_from, sw.imu_from, sw.odometry_from, sw.joint_state_from):
        try:
            read(prefix + data)
        except MessageError:
            pass


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # check_unit_quat's norm of a huge quaternion
@settings(max_examples=300, deadline=None)
@given(st.integers(0, 5), st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), min_size=1, max_size=4))
def test_corrupted_payloads_raise_message_error_or_decode(which, flips) -> None:
    """Bytes of a valid payload overwritten (lengths, counts, names, floats): MessageError or a sample, nothing else."""
    _, payload, read = PAYLOADS[which]
    data = bytearray(payload)
    for at, value in flips:
        data[at % len(data)] = value
    try:
        read(bytes(data))
    except MessageError:
        pass


def test_rclpy_accepts_the_bytes_with_its_trailing_padding_and_so_do_the_decoders() -> None:
    """rclpy's buffers carry uninitialised padding and trailing bytes; the decoders ignore both."""
    msg = PointStamped()
    assert len(serialize_message(msg)) >= len(sw.point_stamped_payload(0.0, (0.0, 0.0), ""))
    js = cv.arrays_to_joint_state(0.1, np.arange(12.0), np.ones(12), np.zeros(12))
    assert outcome(sw.joint_state_from, serialize_message(js) + b"\x01" * 7) == outcome(cv.joint_state_to_arrays, js)
