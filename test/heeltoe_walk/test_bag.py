"""MCAP bags: every contract type round-trips through the schema text (mcap_ros2, as Foxglove
decodes) and through rclpy deserialisation; the file follows rosbag2's ros2 profile."""

from __future__ import annotations

import array
import re
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py import plan_messages as pm
from heeltoe_msgs_py.contract import ALL_TOPICS, JOINT_NAMES, TOPIC_CLOCK, TOPIC_PLAN_JOINT_TRAJECTORY
from heeltoe_walk import bag as bg
from heeltoe_walk.ros.recorder import read_bag_rclpy


def _sample_messages() -> dict[str, Any]:
    """One non-trivial message per contract topic (every contract type)."""
    rng = np.random.default_rng(7)
    t = 12.345678901
    q, dq, tau = rng.normal(size=(3, 12))
    traj = pm.arrays_to_joint_trajectory(np.array([0.0, 0.005, 0.01]), rng.normal(size=(3, 12)), rng.normal(size=(3, 12)))
    path = pm.arrays_to_path(np.array([0.0, 0.1, 0.2]), rng.normal(size=(3, 3)), np.tile([0.0, 0.1, 0.0, 0.995], (3, 1)))
    fps = [np.array([[0, 0], [0.2, 0], [0.2, 0.1], [0, 0.1]]) + i for i in range(2)]
    markers = pm.footsteps_marker_array(fps, fps[:1], rng.normal(size=(5, 2)))
    markers.markers[1].text = "left 1"
    imu = cv.arrays_to_imu(t, [0.0, 0.0, 0.1, 0.995], [0.1, -0.2, 0.3], [0.0, 0.1, 9.81])
    imu.orientation_covariance = list(rng.normal(size=9))
    odom = cv.arrays_to_odometry(t, [1.0, 2.0, 0.55], [0, 0.01, 0, 1.0], [0.6, 0, 0], [0, 0.1, 0])
    odom.pose.covariance = list(rng.normal(size=36))
    diag = DiagnosticArray()
    diag.header = cv.header(t)
    diag.status = [
        DiagnosticStatus(level=DiagnosticStatus.WARN, name="heeltoe_controller", message="WALKING",
                         hardware_id="heeltoe", values=[KeyValue(key="tick_p99_ms", value="1.25")])
    ]
    clock = Clock()
    clock.clock = cv.sec_to_stamp(t)
    wrench = cv.arrays_to_wrench(t, [1.0, -2.0, 400.0], [0.5, 3.0, -0.1], "l_ankle")
    out: dict[str, Any] = {
        "/heeltoe_planner/joint_trajectory": traj,
        "/heeltoe_planner/zmp_reference": path,
        "/heeltoe_planner/com_reference": path,
        "/heeltoe_planner/footsteps": markers,
        "/joint_states": cv.arrays_to_joint_state(t, q, dq, tau),
        "/l_ankle_ft/wrench": wrench,
        "/r_ankle_ft/wrench": cv.arrays_to_wrench(t, [0, 0, 380.0], [0, -1.0, 0], "r_ankle"),
        "/imu/data": imu,
        "/heeltoe_sim/odom": odom,
        "/heeltoe_controller/odom": odom,
        "/clock": clock,
        "/heeltoe_sim/push": cv.arrays_to_wrench(t, [50.0, 0, 0], [0, 0, 0], "base_link"),
        "/joint_commands": cv.arrays_to_joint_state(t, q, dq),
        "/heeltoe_controller/zmp_measured": cv.point_stamped(t, [0.1, 0.02, 0.0]),
        "/heeltoe_controller/zmp_reference": cv.point_stamped(t, [0.11, 0.03, 0.0]),
        "/diagnostics": diag,
    }
    assert set(out) == {s.name for s in ALL_TOPICS}
    return out


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    msgs = _sample_messages()
    path = tmp_path_factory.mktemp("bag") / "walk.mcap"
    with bg.BagWriter(path) as w:
        for spec in ALL_TOPICS:
            w.add_topic(spec.name, spec.msg_type)
        for i, spec in enumerate(ALL_TOPICS):
            w.write(spec.name, serialize_message(msgs[spec.name]), log_time_ns=1_000 + i)
    return path, msgs


def _same(ros: Any, dyn: Any, where: str, ftype: str = "") -> None:
    """Compare an rclpy message (or value) with an mcap_ros2 dynamic decode, field by field
    (float32 fields, which rclpy calls "float", exactly at float32 precision, everything else exactly)."""
    if hasattr(ros, "get_fields_and_field_types"):
        for field, sub in ros.get_fields_and_field_types().items():
            _same(getattr(ros, field), getattr(dyn, field), f"{where}.{field}", sub)
    elif isinstance(ros, (list, tuple, array.array, np.ndarray)):
        assert len(ros) == len(dyn), where
        for i, (a, b) in enumerate(zip(ros, dyn)):
            _same(a, b, f"{where}[{i}]", ftype)
    elif isinstance(ros, bytes):
        assert (ros[0] if len(ros) == 1 else ros) == (dyn if not isinstance(dyn, bytes) else dyn[0]), where
    elif isinstance(ros, (float, np.floating)) and "double" not in ftype:
        assert np.float32(ros) == np.float32(dyn), where
    elif isinstance(ros, (float, np.floating)):
        assert float(ros) == float(dyn), where
    else:
        assert ros == dyn, where


def test_every_contract_type_decodes_from_the_schema_text_alone(written) -> None:
    """mcap_ros2's dynamic decoder (Foxglove's approach) reads every contract type back equal."""
    path, msgs = written
    got = bg.read_bag(path)
    assert set(got) == set(msgs)
    for topic, msg in msgs.items():
        assert len(got[topic]) == 1
        _same(msg, got[topic][0][1], topic)


def test_every_contract_type_round_trips_through_rclpy(written) -> None:
    """read_bag_rclpy returns real ROS message objects equal to what was serialised (float32 at float32 precision)."""
    path, msgs = written
    got = read_bag_rclpy(path)
    for topic, msg in msgs.items():
        (log_time, back), = got[topic]
        assert type(back) is type(msg)
        _same(msg, back, topic)
        assert log_time >= 1_000


def test_read_bag_any_uses_the_registered_decoder_else_mcap_ros2(written, monkeypatch) -> None:
    """read_bag_any decodes with mcap_ros2 by default and with rclpy's message classes once the
    ROS side registered its decoder (use_rclpy_decoder, as walk.py does); same values either way."""
    from heeltoe_walk.ros.recorder import use_rclpy_decoder

    path, msgs = written
    topic = TOPIC_CLOCK.name
    monkeypatch.setattr(bg, "_decoder", None)
    without = bg.read_bag_any(path)
    assert type(without[topic][0][1]) is not Clock
    use_rclpy_decoder()
    with_rclpy = bg.read_bag_any(path)
    assert type(with_rclpy[topic][0][1]) is Clock
    assert set(without) == set(with_rclpy) == set(msgs)
    for t, m in msgs.items():
        _same(m, without[t][0][1], t)


def test_file_follows_the_ros2_mcap_profile(written) -> None:
    """Profile ros2, schemas 'pkg/msg/Type' in ros2msg, cdr channels with rosbag2 QoS metadata."""
    path, _ = written
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    types = {s.name: s for s in summary.schemas.values()}
    assert {s.msg_type for s in ALL_TOPICS} == set(types)
    assert all(s.encoding == "ros2msg" for s in types.values())
    by_topic = {c.topic: c for c in summary.channels.values()}
    assert all(c.message_encoding == "cdr" for c in by_topic.values())
    latched = by_topic[TOPIC_PLAN_JOINT_TRAJECTORY.name].metadata["offered_qos_profiles"]
    assert "durability: transient_local" in latched and "reliability: reliable" in latched
    clock = by_topic[TOPIC_CLOCK.name].metadata["offered_qos_profiles"]
    assert "reliability: best_effort" in clock and "durability: volatile" in clock
    assert by_topic["/heeltoe_sim/odom"].metadata["topic_type_hash"].startswith("RIHS01_")


def test_definition_lists_each_nested_type_once_after_an_80_char_separator() -> None:
    """The complete definition has the root text first, then 80 '=' + 'MSG: pkg/Type' per nested type, once each."""
    text = bg.msg_definition("nav_msgs/msg/Odometry")
    blocks = text.split("\n" + "=" * 80 + "\n")
    assert blocks[0] == Path(bg._interface_file("nav_msgs", "msg", "Odometry", ".msg")).read_text()
    names = [b.splitlines()[0] for b in blocks[1:]]
    assert all(n.startswith("MSG: ") for n in names)
    assert len(names) == len(set(names))
    expected = {"geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose", "geometry_msgs/Point",
                "geometry_msgs/Quaternion", "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist",
                "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time"}
    assert {n[5:] for n in names} == expected


def _fake_package(prefix: Path, pkg: str) -> None:
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True, exist_ok=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg).write_text("")
    msg = prefix / "share" / pkg / "msg"
    msg.mkdir(parents=True)
    (msg / "Outer.msg").write_text(
        "# a comment naming other_pkg/Nothing must not count\n"
        "std_msgs/Header header\n"
        "int32 LIMIT=3\n"
        "Inner[<=3] bounded  # trailing comment\n"
        "Inner[2] fixed\n"
        f"{pkg}/Inner[] unbounded\n"
        "string<=10 short_name\n"
        "float64[<=4] values\n"
    )
    (msg / "Inner.msg").write_text("float64 x\nbuiltin_interfaces/Time t\n")
    (msg / "Legacy.msg").write_text("Header header\nInner inner\n")  # ROS 1 spelling of Header


def test_bare_bounded_and_header_field_types_resolve(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Bare types resolve to the same package, bare Header to std_msgs/Header, arrays of any bound
    are nested types; the result is complete: mcap_ros2 encodes and decodes the type from it.

    (mcap_ros2 itself resolves a bare ``Header`` to the message's own package, so the ROS 1
    spelling is checked on the text only; ROS 2 .msg files always write std_msgs/Header.)"""
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

    pkg = "heeltoe_fake_bag_msgs"
    _fake_package(tmp_path, pkg)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    text = bg.msg_definition(f"{pkg}/msg/Outer")
    assert re.findall(r"^MSG: (\S+)$", text, flags=re.M) == [
        f"{pkg}/Inner", "builtin_interfaces/Time", "std_msgs/Header"
    ]
    legacy = bg.msg_definition(f"{pkg}/msg/Legacy")
    assert re.findall(r"^MSG: (\S+)$", legacy, flags=re.M) == [
        f"{pkg}/Inner", "builtin_interfaces/Time", "std_msgs/Header"
    ]
    enc = serialize_dynamic(f"{pkg}/msg/Outer", text)[f"{pkg}/msg/Outer"]
    dec = generate_dynamic(f"{pkg}/msg/Outer", text)[f"{pkg}/msg/Outer"]
    inner = {"x": 1.5, "t": {"sec": 3, "nanosec": 4}}
    value = {"header": {"stamp": {"sec": 1, "nanosec": 2}, "frame_id": "odom"}, "bounded": [inner],
             "fixed": [inner, inner], "unbounded": [], "short_name": "abc", "values": [1.0, 2.0]}
    back = dec(enc(value))
    assert back.fixed[1].x == 1.5 and back.header.frame_id == "odom" and back.values == [1.0, 2.0]


def test_concurrent_writes_are_all_recorded(tmp_path: Path) -> None:
    """Writes from several threads at once all land in the bag (the writer is thread-safe)."""
    path = tmp_path / "threads.mcap"
    raw = serialize_message(cv.arrays_to_joint_state(1.0, np.zeros(12)))
    w = bg.BagWriter(path, chunk_size=4096)
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    clock_raw = serialize_message(Clock())

    def work(k: int) -> None:
        for i in range(200):
            if k % 2:
                w.write("/joint_states", raw, 10_000 * k + i)
            else:
                w.write("/clock", clock_raw, 10_000 * k + i)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    w.close()
    info = bg.bag_info(path)
    assert info["topics"]["/joint_states"]["count"] == 400
    assert info["topics"]["/clock"]["count"] == 400
    got = read_bag_rclpy(path, topics=["/joint_states"])
    assert list(got["/joint_states"][0][1].name) == list(JOINT_NAMES)


def test_bad_use_raises_bag_error(tmp_path: Path) -> None:
    """An unregistered topic, an unknown type, a conflicting re-registration or a closed bag raise BagError."""
    w = bg.BagWriter(tmp_path / "bad.mcap")
    with pytest.raises(bg.BagError, match="not registered"):
        w.write("/nowhere", b"", 1)
    with pytest.raises(bg.BagError, match="no definition"):
        w.add_topic("/x", "sensor_msgs/msg/NoSuchType")
    with pytest.raises(bg.BagError, match="pkg/msg/Type"):
        w.add_topic("/x", "JointState")
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    with pytest.raises(bg.BagError, match="registered as"):
        w.add_topic("/joint_states", "nav_msgs/msg/Odometry")
    w.close()
    with pytest.raises(bg.BagError, match="closed"):
        w.write("/joint_states", b"", 1)


def test_recorder_records_a_plan_latched_before_it_started(probe, tmp_path: Path) -> None:
    """The Recorder gets a latched plan published before it subscribed (transient local) and every
    state message published while it runs, and the bag holds exactly what it counted."""
    import time

    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from heeltoe_msgs_py.contract import TOPIC_JOINT_STATES
    from heeltoe_walk.ros.recorder import Recorder

    plan_pub = probe.publisher(TOPIC_PLAN_JOINT_TRAJECTORY, JointTrajectory)
    plan = pm.arrays_to_joint_trajectory(np.array([0.0, 0.5]), np.ones((2, 12)))
    plan_pub.publish(plan)
    js_pub = probe.publisher(TOPIC_JOINT_STATES, JointState)
    rec = Recorder(probe.node, tmp_path / "rec.mcap").start()
    deadline = time.monotonic() + 10.0
    while rec.counts[TOPIC_PLAN_JOINT_TRAJECTORY.name] < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    for i in range(50):
        js_pub.publish(cv.arrays_to_joint_state(0.005 * i, np.full(12, float(i))))
    while rec.counts[TOPIC_JOINT_STATES.name] < 50 and time.monotonic() < deadline:
        time.sleep(0.01)
    counts = rec.stop()
    probe.node.destroy_publisher(plan_pub)
    probe.node.destroy_publisher(js_pub)
    assert counts[TOPIC_PLAN_JOINT_TRAJECTORY.name] == 1 and counts[TOPIC_JOINT_STATES.name] == 50
    got = read_bag_rclpy(tmp_path / "rec.mcap")
    assert got[TOPIC_PLAN_JOINT_TRAJECTORY.name][0][1] == plan
    positions = [m.position[0] for _, m in got[TOPIC_JOINT_STATES.name]]
    assert positions == [float(i) for i in range(50)]
    assert bg.bag_info(tmp_path / "rec.mcap")["topics"][TOPIC_JOINT_STATES.name]["count"] == 50
