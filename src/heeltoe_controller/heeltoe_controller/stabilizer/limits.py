"""The one check the walk aids' configs share: a finite number inside its range, else a
ValueError naming the aid, the value and the limit.  (The controller's config checks its own
parameters first, with the node's ranges; this guards an aid built on its own.)"""

from __future__ import annotations

import math


def check_range(owner: str, name: str, value: float, lo: float, hi: float = math.inf, *, positive: bool = False) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number with ``lo <= value <= hi``
    (``lo < value`` with ``positive``: time constants and periods)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{owner}: {name} = {value!r} must be a number")
    low_ok = value > lo if positive else value >= lo
    if not math.isfinite(value) or not low_ok or value > hi:
        bound = f"({lo}, {hi}]" if positive else f"[{lo}, {hi}]"
        raise ValueError(f"{owner}: {name} = {value} is outside {bound}")
