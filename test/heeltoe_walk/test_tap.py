"""The lean subscription loop (heeltoe_walk.ros.tap.Tap) behind walk.py's recorder and its
tick-rate readers (GraphProbe.latest): every message delivered in order with its message info,
only the newest kept by a latest() reader, nothing after drop().  Waits are bounded by counts
(Collector.wait_for), never by a sleep."""

from __future__ import annotations

import threading
import time

import numpy as np

from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py.base_node import qos_profile
from heeltoe_msgs_py.contract import TOPIC_JOINT_STATES
from heeltoe_walk.ros.collector import Collector
from heeltoe_walk.ros.tap import Tap


def _position(m) -> float:  # type: ignore[no-untyped-def]
    return float(m.position[0])


def test_tap_delivers_every_message_in_order_with_its_info(probe) -> None:  # type: ignore[no-untyped-def]
    from sensor_msgs.msg import JointState

    got: list[tuple[float, dict]] = []
    done = threading.Event()

    def on_message(msg, info) -> None:  # type: ignore[no-untyped-def]
        got.append((_position(msg), info))
        if len(got) == 200:
            done.set()

    tap = Tap("heeltoe_test_tap", context=probe.node.context)
    try:
        qos = qos_profile(TOPIC_JOINT_STATES)
        qos.depth = 1000
        sub = tap.subscribe("/tap_test/js", JointState, qos, on_message)
        pub = probe.publisher("/tap_test/js", JointState, qos)
        col = Collector()
        col.subscription = sub  # type: ignore[attr-defined]
        col.wait_matched(1)
        for i in range(200):
            pub.publish(cv.arrays_to_joint_state(0.005 * i, np.full(12, float(i))))
        assert done.wait(timeout=20.0), f"{len(got)} of 200 messages"
        assert [p for p, _ in got] == [float(i) for i in range(200)]
        assert all(info["received_timestamp"] > 0 and info["source_timestamp"] > 0 for _, info in got)
        assert tap.errors == []
    finally:
        tap.close()


def test_latest_keeps_the_newest_two_and_drop_ends_delivery(probe) -> None:  # type: ignore[no-untyped-def]
    from sensor_msgs.msg import JointState

    col = probe.latest(TOPIC_JOINT_STATES.name.replace("/", "/tap_latest_", 1), JointState, TOPIC_JOINT_STATES.qos)
    pub = probe.publisher(col.subscription.topic_name, JointState, TOPIC_JOINT_STATES.qos)
    col.wait_matched(1)
    for i in range(50):
        pub.publish(cv.arrays_to_joint_state(0.005 * i, np.full(12, float(i))))
    col.wait_for(1, timeout=20.0, predicate=lambda m: _position(m) == 49.0)
    assert len(col.messages) <= 2 and _position(col.last) == 49.0
    probe.drop(col)  # the tap's subscription destroyed: the publisher matches no reader any more
    deadline = time.monotonic() + 20.0  # polled: the graph update is asynchronous
    while pub.get_subscription_count() > 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert pub.get_subscription_count() == 0
