"""Which parameters a node declares, and what to say about a name it does not declare (rclpy-free).

rclpy keeps an override of a parameter the node never declares (``-p name:=value``, a
``--params-file`` key, walk.py's ``--param node.name:=value``) without a word, so a typo runs
the default.  heeltoe refuses such names instead: every node at start-up
(:func:`heeltoe_msgs_py.base_node.check_parameter_overrides`, unless its ``strict_parameters``
is false) and ``walk.py`` before it starts anything.  Both name the declared parameters closest
to the typo (:func:`unknown_parameter_reason`).

The names walk.py checks against are the node's own declarations: each node keeps them in one
method, run here against a :class:`DeclarationRecorder` (:func:`declared_names`) instead of
against a node, so no list is written twice.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

# rclpy declares these in every node (rclpy.time_source, rclpy.type_description_service)
ROS_PARAMETERS = ("use_sim_time", "start_type_description_service")
STRICT_PARAMETERS = "strict_parameters"  # heeltoe_msgs_py.base_node declares it in every heeltoe node
STRICT_PARAMETERS_DEFAULT = True
COMMON_PARAMETERS = (*ROS_PARAMETERS, STRICT_PARAMETERS)


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter declaration, ROS-free: its type is its default's (bool, int, float, str);
    ``lo``/``hi`` bound a number, ``choices`` a string (declared on a node by
    :func:`heeltoe_msgs_py.base_node.declare_specs`)."""

    name: str
    default: bool | int | float | str
    description: str
    lo: float = 0.0
    hi: float = 0.0
    read_only: bool = False
    choices: tuple[str, ...] | None = None


def check_range(name: str, value: float, lo: float, hi: float) -> str | None:
    """``None`` if ``lo <= value <= hi`` and finite, else a reason naming the parameter and limit."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"{name} = {value!r} must be a number"
    if not math.isfinite(value):
        return f"{name} = {value} must be finite (allowed range [{lo}, {hi}])"
    if value < lo or value > hi:
        return f"{name} = {value} is outside the allowed range [{lo}, {hi}]"
    return None


def closest_names(name: str, declared: Iterable[str], n: int = 3, cutoff: float = 0.6, spread: float = 0.1) -> list[str]:
    """The names of ``declared`` most similar to ``name``, best first: at most ``n``, each with a
    difflib similarity ratio >= ``cutoff`` and within ``spread`` of the best one's."""
    scored = sorted(
        ((difflib.SequenceMatcher(None, name, d).ratio(), d) for d in set(declared)), key=lambda x: (-x[0], x[1])
    )
    if not scored or scored[0][0] < cutoff:
        return []
    best = scored[0][0]
    return [d for r, d in scored[:n] if r >= cutoff and r >= best - spread]


def unknown_parameter_reason(node: str, name: str, declared: Iterable[str]) -> str:
    """One line: ``"<node> has no parameter '<name>'; did you mean '<closest>'?"`` (or, with no
    close name, the node's declared names)."""
    names = sorted(set(declared))
    near = closest_names(name, names)
    if near:
        quoted = [f"'{x}'" for x in near]
        hint = "did you mean " + (quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]) + "?"
    else:
        hint = "its parameters are " + ", ".join(names)
    return f"{node} has no parameter '{name}'; {hint}"


class _Declared:
    """What ``declare_parameter`` returns to the declaration code: the default as ``.value``."""

    def __init__(self, name: str, value: Any) -> None:
        self.name = name
        self.value = value


class DeclarationRecorder:
    """Stands in for a node while its parameter declarations run: records each name and default.

    Offers the part of ``rclpy.node.Node`` declaration code uses: ``declare_parameter``,
    ``declare_parameters``, ``has_parameter`` and ``get_parameter`` (the default)."""

    def __init__(self) -> None:
        self.defaults: dict[str, Any] = {}

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.defaults)

    def declare_parameter(self, name: str, value: Any = None, descriptor: Any = None, ignore_override: bool = False) -> _Declared:
        self.defaults[name] = value
        return _Declared(name, value)

    def declare_parameters(
        self, namespace: str, parameters: Iterable[tuple[Any, ...]], ignore_override: bool = False
    ) -> list[_Declared]:
        out = []
        for entry in parameters:
            full = f"{namespace}.{entry[0]}" if namespace else str(entry[0])
            out.append(self.declare_parameter(full, entry[1] if len(entry) > 1 else None))
        return out

    def has_parameter(self, name: str) -> bool:
        return name in self.defaults

    def get_parameter(self, name: str) -> _Declared:
        return _Declared(name, self.defaults[name])


def declared_names(declare: Callable[[Any], None]) -> tuple[str, ...]:
    """Every parameter name a heeltoe node has: those ``declare(node)`` declares (run against a
    :class:`DeclarationRecorder`), then rclpy's and heeltoe's own (:data:`COMMON_PARAMETERS`)."""
    rec = DeclarationRecorder()
    declare(rec)
    return rec.names + tuple(n for n in COMMON_PARAMETERS if n not in rec.defaults)


def declared_defaults(declare: Callable[[Any], None]) -> dict[str, Any]:
    """Each parameter ``declare(node)`` declares (run against a :class:`DeclarationRecorder`) with
    the default the node declares it with (before any override or parameter file), and heeltoe's
    own :data:`STRICT_PARAMETERS` (rclpy's are not included)."""
    rec = DeclarationRecorder()
    declare(rec)
    return {**rec.defaults, STRICT_PARAMETERS: STRICT_PARAMETERS_DEFAULT}

