"""Record the contract topics of a walk into an MCAP bag (:mod:`heeltoe_walk.bag`) in the context
of an existing rclpy node (e.g. ``GraphProbe.node``).

The subscriptions live on a :class:`heeltoe_walk.ros.tap.Tap` (a node of their own, drained by
one lean loop; the probe's executor cost several times more CPU per message, on the cores the
lockstep walk needs).  Each topic is subscribed ``raw=True`` (the callback gets the CDR bytes; nothing is
deserialised) with the topic's contract QoS: the latched plan topics are transient-local, so a
plan published before recording started is still delivered and recorded; ``/clock`` is best
effort, as its publisher offers.  The history depth is raised (``history_depth``, default 1000;
depth does not affect compatibility) so a busy executor does not drop messages.  The callback only puts
``(topic, bytes, log time, publish time)`` on a queue; a writer thread appends to the bag.  The log time is the middleware's
receive time (``received_timestamp`` of the message info, wall clock [ns], what rosbag2 records), the
publish time its ``source_timestamp``; ``time.time_ns()`` when the middleware reports none.
"""

from __future__ import annotations

import importlib
import logging
import os
import queue
import threading
import time
from collections.abc import Iterable
from functools import cache
from pathlib import Path
from typing import Any, Literal

from rclpy.node import Node

from heeltoe_msgs_py.base_node import qos_profile
from heeltoe_msgs_py.contract import RECORDED_TOPICS, TopicSpec
from heeltoe_walk import bag as _bag
from heeltoe_walk.bag import BagError, BagWriter, iter_raw, split_type
from heeltoe_walk.ros.tap import Tap

_log = logging.getLogger(__name__)
_STOP = object()


# types whose serialisation starts with a builtin_interfaces/Time (a std_msgs/Header first, or
# rosgraph_msgs/Clock): their stamp is readable from the raw CDR bytes without deserialising
STAMP_FIRST_TYPES = frozenset({
    "sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu", "geometry_msgs/msg/WrenchStamped",
    "geometry_msgs/msg/PointStamped", "nav_msgs/msg/Odometry", "nav_msgs/msg/Path",
    "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock",
})


def _cdr_stamp_ns(data: bytes) -> int | None:
    """Time (sec int32, nanosec uint32) right after the 4-byte CDR encapsulation header [ns]."""
    kind = data[1]
    order: Literal["little", "big"] = "little" if kind in (1, 3) else "big"
    sec = int.from_bytes(data[4:8], order, signed=True)
    nsec = int.from_bytes(data[8:12], order, signed=False)
    if nsec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nsec


@cache
def message_class(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Type`` (``rosidl_runtime_py`` if present, else importlib)."""
    pkg, ns, name = split_type(type_name)
    try:
        from rosidl_runtime_py.utilities import get_message

        return get_message(f"{pkg}/{ns}/{name}")
    except ImportError:
        pass
    except (AttributeError, ValueError, ModuleNotFoundError) as err:
        raise BagError(f"message type '{type_name}' is not importable: {err}") from err
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
        return getattr(module, name)
    except (ImportError, AttributeError) as err:
        raise BagError(f"message type '{type_name}' is not importable: {err}") from err


class Recorder:
    """Raw-subscribe to ``topics`` (default: every contract topic and the commands to the planner,
    ``RECORDED_TOPICS``) on ``node`` and write ``bag_path``.

    ``start()`` creates the bag and the subscriptions; ``stop()`` destroys the subscriptions,
    drains the queue, closes the bag and returns the per-topic counts.  Also a context manager.
    """

    def __init__(
        self,
        node: Node,
        bag_path: str | os.PathLike[str],
        topics: Iterable[TopicSpec] = RECORDED_TOPICS,
        compression: str = "zstd",
        history_depth: int = 1000,
    ) -> None:
        self.node = node
        self.bag_path = Path(bag_path)
        self.topics = tuple(topics)
        self.compression = compression
        self.history_depth = int(history_depth)
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._subs: list[Any] = []
        self._tap: Tap | None = None
        self._writer: BagWriter | None = None
        self._thread: threading.Thread | None = None
        self._received: dict[str, int] = {t.name: 0 for t in self.topics}
        self._newest_ns: dict[str, int] = {}
        self._stamped = {t.name for t in self.topics if t.msg_type in STAMP_FIRST_TYPES}
        self._errors = 0

    # ---- life cycle -------------------------------------------------------------------------
    def start(self) -> Recorder:
        if self._writer is not None:
            raise RuntimeError(f"recorder for {self.bag_path} already started")
        self._writer = BagWriter(self.bag_path, compression=self.compression)
        for spec in self.topics:
            self._writer.add_topic(spec.name, spec.msg_type, spec.qos)
        self._thread = threading.Thread(target=self._drain, name="bag-writer", daemon=True)
        self._thread.start()
        self._tap = Tap(f"{self.node.get_name()}_recorder", context=self.node.context)
        for spec in self.topics:
            cls = message_class(spec.msg_type)
            qos = qos_profile(spec)
            # the depth does not affect QoS compatibility; a deep queue rides out executor
            # hiccups on a loaded machine instead of dropping state messages
            qos.depth = max(qos.depth, self.history_depth)
            self._subs.append(self._tap.subscribe(spec.name, cls, qos, self._callback_for(spec.name), raw=True))
        _log.info("recording %d topics to %s", len(self.topics), self.bag_path)
        return self

    def stop(self) -> dict[str, int]:
        """Stop recording and close the bag; returns the messages written per topic."""
        if self._tap is not None:
            try:
                self._tap.close()  # its thread stops, then its subscriptions go with its node
            except Exception:  # noqa: BLE001 - context already shut down: nothing left to stop
                pass
            self._tap = None
        self._subs.clear()
        if self._thread is not None:
            self._queue.put(_STOP)
            self._thread.join()
            self._thread = None
        if self._writer is not None:
            self._writer.close()
        return self.counts

    def __enter__(self) -> Recorder:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---- state ------------------------------------------------------------------------------
    @property
    def counts(self) -> dict[str, int]:
        """Messages received per topic so far (all are written by the time ``stop()`` returns)."""
        return dict(self._received)

    def newest_stamp_ns(self, topic: str) -> int | None:
        """The ``header.stamp`` (``clock`` for /clock) of the latest message received on ``topic``
        [ns] -- per topic messages arrive in order, so after a sim reset it is the new episode's --
        or None (nothing yet, or a type whose first field is not a stamp)."""
        return self._newest_ns.get(topic)

    @property
    def write_errors(self) -> int:
        return self._errors

    @property
    def recording(self) -> bool:
        return bool(self._subs)

    # ---- internals --------------------------------------------------------------------------
    def _callback_for(self, topic: str) -> Any:
        put = self._queue.put
        received = self._received
        newest = self._newest_ns
        stamped = topic in self._stamped

        # two required parameters: rclpy then passes the message info (receive/source stamps)
        def on_message(data: bytes, info: Any) -> None:
            now = time.time_ns()
            log_ns = now
            pub_ns = None
            if isinstance(info, dict):
                log_ns = int(info.get("received_timestamp") or now)
                pub_ns = int(info.get("source_timestamp") or log_ns)
            received[topic] += 1
            if stamped and len(data) >= 12:
                ns = _cdr_stamp_ns(data)
                if ns is not None:
                    newest[topic] = ns  # the latest received (a topic arrives in order; a sim reset goes back)
            put((topic, data, log_ns, pub_ns))

        return on_message

    def _drain(self) -> None:
        assert self._writer is not None
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            topic, data, log_ns, pub_ns = item
            try:
                self._writer.write(topic, data, log_ns, pub_ns)
            except Exception as err:  # noqa: BLE001 - count, log once, keep recording
                self._errors += 1
                if self._errors == 1:
                    _log.error("bag write failed on %s: %s", topic, err)


def read_bag_rclpy(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """{topic: [(log_time_ns, msg), ...]} of an MCAP bag as real ROS message objects (rclpy's
    deserialiser; :func:`heeltoe_walk.bag.read_bag` decodes from the schema text instead)."""
    from rclpy.serialization import deserialize_message

    out: dict[str, list[tuple[int, Any]]] = {}
    for topic, schema_name, log_time, _pub, data in iter_raw(path, topics):
        cls = message_class(schema_name)
        out.setdefault(topic, []).append((log_time, deserialize_message(data, cls)))
    return out


def use_rclpy_decoder() -> None:
    """Make :func:`heeltoe_walk.bag.read_bag_any` (the metrics', the renderer's) decode with
    :func:`read_bag_rclpy`."""
    _bag.set_decoder(read_bag_rclpy)
