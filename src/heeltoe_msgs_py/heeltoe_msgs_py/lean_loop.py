"""A lean wait loop for a node's high-rate subscriptions (issue #13: the lockstep's hot path).

rclpy's executors rebuild their wait set from every entity of their nodes in Python on each wait
and run one callback per ``spin_once``: 250-450 us of CPU per message on this 2-core machine
(measured: a publish / wait / answer round trip costs the waiting side 457 us through a
``SingleThreadedExecutor`` against 137 us waiting on the one subscription, 76 us with the
message taken as CDR bytes).  A :class:`LeanLoop` owns one thread that waits on a wait set of
*its* subscriptions only (and a guard condition that wakes it for changes and close), drains
every ready subscription (``take`` until empty) and hands the messages over in the order they
arrived (the middleware's ``received_timestamp``, across topics) before it waits again.

Its subscriptions are created on a node the caller owns -- the graph shows that node as their
subscriber, exactly as with ``Node.create_subscription`` -- but they are **not registered with
the node**, so no executor that spins the node ever waits on or takes from them: the node's
executor keeps its services, parameters and other topics, the lean loop its hot topics.  The
loop's callbacks run on its thread, concurrently with the node's executor; whatever both touch
needs a lock: given ``lock``, the loop runs every callback under it, and :meth:`LeanLoop.locked`
wraps the node's executor callbacks in the same lock.

Callbacks get ``(message, info)`` (``info``: the middleware's message info dict,
``received_timestamp`` / ``source_timestamp`` [ns]); ``raw=True`` hands over the CDR bytes.
:meth:`LeanLoop.subscribe` and :meth:`LeanLoop.unsubscribe` may be called at any time (the loop
rebuilds its wait set on its next wake-up); :meth:`LeanLoop.close` stops the thread and destroys
the subscriptions (before the node is destroyed).  An exception in a callback is kept in
``errors`` (and handed to ``on_error``) and the loop goes on.  ``priority`` > 0 runs the thread
under ``SCHED_FIFO`` (:mod:`heeltoe_msgs_py.realtime`; a refusal goes to ``on_error``).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.type_support import check_is_valid_msg_type

from heeltoe_msgs_py.realtime import set_thread_priority, thread_policy

WAIT_NS = 50_000_000  # [ns] one wait's bound: the thread sees close() at least this often


class LeanSubscription:
    """One subscription of a :class:`LeanLoop`: its rclpy handle, type, topic and callback."""

    def __init__(self, handle: Any, msg_type: Any, topic: str, raw: bool, callback: Callable[[Any, Any], None]) -> None:
        self.handle, self.msg_type, self.topic, self.raw, self.callback = handle, msg_type, topic, raw, callback

    @property
    def topic_name(self) -> str:
        return str(self.handle.get_topic_name())

    def get_publisher_count(self) -> int:
        """The number of publishers matched (as ``rclpy.subscription.Subscription.get_publisher_count``)."""
        with self.handle:
            return int(self.handle.get_publisher_count())


class LeanLoop:
    """See the module docstring.  ``node``: the node that owns the subscriptions; ``name``: the
    thread's name; ``on_error``: called with ``repr(exception)`` of a failing callback; ``lock``:
    held around every callback (None: none)."""

    def __init__(self, node: Node, name: str, on_error: Callable[[str], None] | None = None,
                 lock: Any = None, priority: int = 0) -> None:
        self.node = node
        self.priority = priority  # SCHED_FIFO priority of the loop's thread (0: normal; heeltoe_msgs_py.realtime)
        self.policy = "normal"  # the thread's scheduling policy once it runs ('fifo N' or 'normal')
        self.priority_refused: str | None = None  # why the priority could not be set
        self.lock = lock if lock is not None else contextlib.nullcontext()
        self._lock = threading.Lock()
        self._subs: list[LeanSubscription] = []
        self._changed = True
        self._closing = False
        self.errors: list[str] = []
        self._on_error = on_error
        self._wake = _rclpy.GuardCondition(node.context.handle)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def subscribe(self, topic: str, msg_type: Any, qos: QoSProfile, callback: Callable[[Any, Any], None],
                  raw: bool = False) -> LeanSubscription:
        """Subscribe ``topic`` on the node; ``callback(message, info)`` runs on the loop's thread."""
        check_is_valid_msg_type(msg_type)  # imports the type support
        with self.node.handle:
            handle = _rclpy.Subscription(self.node.handle, msg_type, topic, qos.get_c_qos_profile())
        sub = LeanSubscription(handle, msg_type, topic, raw, callback)
        with self._lock:
            self._subs.append(sub)
            self._changed = True
        self._wake.trigger_guard_condition()
        return sub

    def locked(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``fn`` run under the loop's lock (for the node's executor callbacks)."""
        def run(*args: Any) -> Any:
            with self.lock:
                return fn(*args)
        return run

    def unsubscribe(self, sub: LeanSubscription) -> None:
        """Stop delivering ``sub``'s messages and destroy it (freed once the loop let go of it)."""
        with self._lock:
            self._subs = [s for s in self._subs if s is not sub]
            self._changed = True
        self._wake.trigger_guard_condition()
        sub.handle.destroy_when_not_in_use()

    def close(self) -> None:
        """Stop the thread and destroy the subscriptions (idempotent)."""
        if self._closing:
            return
        self._closing = True
        self._wake.trigger_guard_condition()
        self._thread.join(timeout=2.0)
        with self._lock:
            subs, self._subs = self._subs, []
        for sub in subs:
            sub.handle.destroy_when_not_in_use()
        self._wake.destroy_when_not_in_use()

    def _run(self) -> None:
        if self.priority > 0:
            self.priority_refused = set_thread_priority(self.priority)
            if self.priority_refused and self._on_error is not None:
                self._on_error(self.priority_refused)
        self.policy = thread_policy()
        entered: list[Any] = []  # handles held open while they are in the wait set
        subs: list[LeanSubscription] = []
        ws: Any = None
        with self._wake:
            try:
                while not self._closing and self.node.context.ok():
                    with self._lock:
                        if self._changed:
                            for h in entered:
                                h.__exit__(None, None, None)
                            subs, entered, self._changed = list(self._subs), [], False
                            for sub in subs:
                                sub.handle.__enter__()
                                entered.append(sub.handle)
                            ws = _rclpy.WaitSet(len(subs), 1, 0, 0, 0, 0, self.node.context.handle)
                    self._wait_and_take(ws, subs)
            finally:
                for h in entered:
                    h.__exit__(None, None, None)

    def _wait_and_take(self, ws: Any, subs: list[LeanSubscription]) -> None:
        ws.clear_entities()
        for sub in subs:
            ws.add_subscription(sub.handle)
        ws.add_guard_condition(self._wake)
        ws.wait(WAIT_NS)
        ready = ws.get_ready_entities("subscription")
        batch: list[tuple[int, int, LeanSubscription, Any, Any]] = []
        for i, sub in enumerate(subs):
            if sub.handle.pointer in ready:
                while (got := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                    batch.append((int(got[1].get("received_timestamp", 0)), i, sub, *got))
        # in the order they arrived, across topics (as an executor's event queue would hand them
        # over): the sim's /joint_states, published last, closes a tick's set after its wrenches
        batch.sort(key=lambda b: (b[0], b[1]))
        for _t, _i, sub, msg, info in batch:
            try:
                with self.lock:
                    sub.callback(msg, info)
            except Exception as err:  # noqa: BLE001 - one bad message must not end the loop
                self.errors.append(repr(err))
                if self._on_error is not None:
                    self._on_error(repr(err))
