"""Messages received on one topic by a :class:`heeltoe_walk.ros.probe.GraphProbe` subscription."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any


class Collector:
    """Messages received on one topic (thread-safe list + condition); ``keep``: only the newest that many."""

    def __init__(self, keep: int | None = None) -> None:
        self.messages: list[Any] = []
        self.keep = keep
        self._cond = threading.Condition()

    def _cb(self, msg: Any) -> None:
        with self._cond:
            self.messages.append(msg)
            if self.keep is not None and len(self.messages) > self.keep:
                del self.messages[:-self.keep]
            self._cond.notify_all()

    def wait_matched(self, n: int = 1, timeout: float = 15.0) -> None:
        """Block until this subscription has matched ``n`` publishers: a publisher in the graph
        (``wait_for_publishers``) may not have matched a new subscription yet, and a volatile
        message it sends before that never arrives here."""
        sub = getattr(self, "subscription", None)
        if sub is None:
            raise RuntimeError("Collector.wait_matched: not created by GraphProbe.collect")
        deadline = time.monotonic() + timeout
        while sub.get_publisher_count() < n:
            if time.monotonic() > deadline:
                raise TimeoutError(f"subscription on {sub.topic_name} matched {sub.get_publisher_count()} of {n} publishers")
            time.sleep(0.01)

    def wait_for(self, n: int = 1, timeout: float = 10.0, predicate: Callable[[Any], bool] | None = None) -> list[Any]:
        """Block until ``n`` messages (matching ``predicate``) arrived; return them."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                got = [m for m in self.messages if predicate is None or predicate(m)]
                if len(got) >= n:
                    return got
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"got {len(got)} of {n} messages within {timeout} s")
                self._cond.wait(left)

    def clear(self) -> None:
        with self._cond:
            self.messages.clear()

    @property
    def last(self) -> Any:
        with self._cond:
            return self.messages[-1] if self.messages else None
