"""A lean subscription loop for high-rate topics: walk.py's recorder and its latest-value readers.

rclpy's executors rebuild their wait set from every entity of their nodes in Python on each
wait and run one callback per ``spin_once``; walk.py's probe node (collectors, service clients,
its parameter services) paid about 0.25-0.45 ms of CPU per message that way, and a lockstep
walk sends it 10-14 messages per 5 ms tick on the same 2 cores the sim and the controller need.
A :class:`Tap` owns a node of its own (no parameter or type-description services, never added
to an executor) and a :class:`heeltoe_msgs_py.lean_loop.LeanLoop` on it: one thread that waits
on its subscriptions only and drains every ready one before it waits again (about 50 us per
message).

Callbacks run on the tap's thread with ``(message, info)`` (``info``: the middleware's message
info dict, ``received_timestamp`` / ``source_timestamp`` [ns]); ``raw=True`` hands over the CDR
bytes.  :meth:`Tap.subscribe` and :meth:`Tap.unsubscribe` may be called at any time;
:meth:`Tap.close` stops the thread, then destroys the node.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

from heeltoe_msgs_py.lean_loop import LeanLoop, LeanSubscription


class Tap:
    """See the module docstring.  ``name``: the tap's node name; ``context``: rclpy's (default: the global one)."""

    def __init__(self, name: str, context: Context | None = None) -> None:
        overrides = [Parameter("use_sim_time", value=False), Parameter("start_type_description_service", value=False)]
        self.node = Node(name, context=context, start_parameter_services=False, parameter_overrides=overrides)
        self._loop = LeanLoop(self.node, f"tap-{name}")
        self.errors = self._loop.errors  # exceptions raised by callbacks (the loop goes on)
        self._closed = False

    def subscribe(self, topic: str, msg_type: Any, qos: QoSProfile, callback: Callable[[Any, Any], None],
                  raw: bool = False) -> LeanSubscription:
        """Subscribe ``topic``; ``callback(message, info)`` runs on the tap's thread.  Returns the subscription."""
        return self._loop.subscribe(topic, msg_type, qos, callback, raw=raw)

    def unsubscribe(self, sub: LeanSubscription) -> None:
        """Stop delivering ``sub``'s messages and destroy it."""
        self._loop.unsubscribe(sub)

    def close(self) -> None:
        """Stop the thread and destroy the node (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._loop.close()
        self.node.destroy_node()
