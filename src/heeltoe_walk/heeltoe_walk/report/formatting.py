"""Values as report text: ``fmt`` (n/a, yes/no, percentages, format specs, lists)."""

from __future__ import annotations

from typing import Any


def fmt(value: Any, spec: str = ".4g") -> str:
    """``value`` for a table cell: None -> n/a, bool -> yes/no, ``spec`` ``"pct"`` -> percent of a fraction."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if spec == "pct" and isinstance(value, (int, float)):
        return f"{100.0 * value:.1f}"
    if isinstance(value, (int, float)) and spec:
        try:
            return format(value, spec)
        except (TypeError, ValueError):
            return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(fmt(v) for v in value) + "]"
    return str(value)
