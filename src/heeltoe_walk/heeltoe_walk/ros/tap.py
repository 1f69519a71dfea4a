"""A lean subscription loop for high-rate topics: walk.py's recorder and its latest-value readers.

rclpy's executors rebuild their wait set from every entity of their nodes in Python on each
wait and run one callback per ``spin_once``; walk.py's probe node (collectors, service clients,
its parameter services) paid about 0.25-0.45 ms of CPU per message that way, and a lockstep
walk sends it 10-14 messages per 5 ms tick on the same 2 cores the sim and the controller need.
A :class:`Tap` owns a node of its own (no parameter or type-description services, never added
to an executor) and one thread that waits on a wait set of its subscriptions only and drains
every ready subscription (``take`` until empty) before it waits again: about 50 us per message.

Callbacks run on the tap's thread with ``(message, info)`` (``info``: the middleware's message
info dict, ``received_timestamp`` / ``source_timestamp`` [ns]); ``raw=True`` hands over the CDR
bytes.  :meth:`Tap.subscribe` and :meth:`Tap.unsubscribe` may be called at any time (the loop
rebuilds its wait set on the next wake-up); :meth:`Tap.close` stops the thread, then destroys
the node.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from rclpy.context import Context
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

WAIT_NS = 50_000_000  # [ns] one wait's bound: the thread sees close() at least this often


class Tap:
    """See the module docstring.  ``name``: the tap's node name; ``context``: rclpy's (default: the global one)."""

    def __init__(self, name: str, context: Context | None = None) -> None:
        overrides = [Parameter("use_sim_time", value=False), Parameter("start_type_description_service", value=False)]
        self.node = Node(name, context=context, start_parameter_services=False, parameter_overrides=overrides)
        self._lock = threading.Lock()
        self._subs: list[tuple[Any, Callable[[Any, Any], None]]] = []  # (subscription, callback)
        self._changed = True
        self._closing = False
        self.errors: list[str] = []  # exceptions raised by callbacks (the loop goes on)
        self._wake = self.node.create_guard_condition(lambda: None)
        self._thread = threading.Thread(target=self._run, name=f"tap-{name}", daemon=True)
        self._thread.start()

    def subscribe(self, topic: str, msg_type: Any, qos: QoSProfile, callback: Callable[[Any, Any], None],
                  raw: bool = False) -> Any:
        """Subscribe ``topic``; ``callback(message, info)`` runs on the tap's thread.  Returns the subscription."""
        sub = self.node.create_subscription(msg_type, topic, lambda *_: None, qos, raw=raw)
        with self._lock:
            self._subs.append((sub, callback))
            self._changed = True
        self._wake.trigger()
        return sub

    def unsubscribe(self, sub: Any) -> None:
        """Stop delivering ``sub``'s messages and destroy it (rclpy frees it once the loop let go of it)."""
        with self._lock:
            self._subs = [(s, cb) for s, cb in self._subs if s is not sub]
            self._changed = True
        self._wake.trigger()
        self.node.destroy_subscription(sub)

    def close(self) -> None:
        """Stop the thread and destroy the node (idempotent)."""
        if self._closing:
            return
        self._closing = True
        self._wake.trigger()
        self._thread.join(timeout=2.0)
        self.node.destroy_node()

    def _run(self) -> None:
        entered: list[Any] = []  # handles held open while they are in the wait set
        subs: list[tuple[Any, Callable[[Any, Any], None]]] = []
        wake = self._wake.handle
        with wake:
            try:
                while not self._closing and self.node.context.ok():
                    with self._lock:
                        if self._changed:
                            for h in entered:
                                h.__exit__(None, None, None)
                            subs, entered, self._changed = list(self._subs), [], False
                            for sub, _cb in subs:
                                sub.handle.__enter__()
                                entered.append(sub.handle)
                            ws = _rclpy.WaitSet(len(subs), 1, 0, 0, 0, 0, self.node.context.handle)
                    self._wait_and_take(ws, subs, wake, self.errors)
            finally:
                for h in entered:
                    h.__exit__(None, None, None)

    @staticmethod
    def _wait_and_take(ws: Any, subs: list[tuple[Any, Callable[[Any, Any], None]]], wake: Any, errors: list[str]) -> None:
        ws.clear_entities()
        for sub, _cb in subs:
            ws.add_subscription(sub.handle)
        ws.add_guard_condition(wake)
        ws.wait(WAIT_NS)
        ready = ws.get_ready_entities("subscription")
        for sub, cb in subs:
            if sub.handle.pointer in ready:
                while (got := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                    try:
                        cb(*got)
                    except Exception as err:  # noqa: BLE001 - one bad message must not end the loop
                        errors.append(repr(err))
