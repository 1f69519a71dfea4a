"""The lean loop (heeltoe_msgs_py.lean_loop.LeanLoop) behind the nodes' lockstep topics: its
subscriptions belong to the node in the graph but not to its executor, its callbacks run under
its lock, a failing callback is kept and the loop goes on.  Waits are bounded by counts."""

from __future__ import annotations

import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor

from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py import sensor_wire as sw
from heeltoe_msgs_py.base_node import qos_profile
from heeltoe_msgs_py.contract import TOPIC_JOINT_STATES
from heeltoe_msgs_py.lean_loop import LeanLoop


def _wait(pred, what: str, timeout: float = 20.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, what
        time.sleep(0.005)


def test_a_lean_subscription_is_the_nodes_in_the_graph_but_not_its_executors(probe) -> None:  # type: ignore[no-untyped-def]
    from sensor_msgs.msg import JointState

    node = rclpy.create_node("heeltoe_test_lean_owner", context=probe.node.context)
    lock = threading.RLock()
    got: list[tuple[float, bool]] = []
    lane = LeanLoop(node, "lean-test", lock=lock)
    ex = SingleThreadedExecutor(context=probe.node.context)
    ex.add_node(node)
    try:
        qos = qos_profile(TOPIC_JOINT_STATES)
        def on_raw(data: bytes, _info: object) -> None:
            js, _stamp, _frame = sw.joint_state_from(data)
            got.append((float(js.position[0]), lock._is_owned()))  # type: ignore[attr-defined]
            if len(got) == 3:
                raise RuntimeError("a bad callback")
        sub = lane.subscribe("/lean_test/js", JointState, qos, on_raw, raw=True)
        assert all(s.topic_name != "/lean_test/js" for s in node.subscriptions)  # not the executor's
        pub = probe.publisher("/lean_test/js", JointState, qos)
        _wait(lambda: sub.get_publisher_count() >= 1, "matched")
        infos = probe.node.get_subscriptions_info_by_topic("/lean_test/js")
        assert [i.node_name for i in infos] == ["heeltoe_test_lean_owner"]
        for i in range(50):
            pub.publish(cv.arrays_to_joint_state(0.005 * i, np.full(12, float(i))))
            ex.spin_once(timeout_sec=0.0)  # the executor never sees the messages
        _wait(lambda: len(got) == 50, f"{len(got)} of 50")
        assert [p for p, _ in got] == [float(i) for i in range(50)]
        assert all(owned for _, owned in got)  # every callback under the lock
        assert lane.errors == ["RuntimeError('a bad callback')"]  # kept; the loop went on
        wrapped = lane.locked(lambda x: (x, lock._is_owned()))  # type: ignore[attr-defined]
        assert wrapped(7) == (7, True)
    finally:
        lane.close()
        ex.shutdown()
        node.destroy_node()
