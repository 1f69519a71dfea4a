"""The leg FK of the tick's measured joints, computed once (issue #13 item 3).

The trunk estimator and the controller's measured-ZMP step both need each leg's sole pose in
base_link for the same observation's joints; :class:`LastFk` wraps ``fk(side, q6)`` and returns
the last result of a side while its joint vector is bitwise the same (``q6.tobytes()``), so the
second call of a tick costs a byte comparison. The results are the wrapped function's own (bit
for bit) and must be treated as read-only by the callers (every caller only reads them).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

FkResult = tuple[np.ndarray, np.ndarray]


class LastFk:
    """``fk(side, q6) -> (R, p)`` remembering the last answer per side."""

    __slots__ = ("_fk", "_last", "hits", "misses")

    def __init__(self, fk: Callable[[str, Any], FkResult]) -> None:
        self._fk = fk
        self._last: dict[str, tuple[bytes, FkResult]] = {}
        self.hits = 0
        self.misses = 0

    def __call__(self, side: str, q6: Any) -> FkResult:
        if not isinstance(q6, np.ndarray) or q6.dtype != np.float64:
            return self._fk(side, q6)  # not a float64 vector: no key, computed every time
        key = q6.tobytes()
        last = self._last.get(side)
        if last is not None and last[0] == key:
            self.hits += 1
            return last[1]
        res = self._fk(side, q6)
        self._last[side] = (key, res)
        self.misses += 1
        return res
