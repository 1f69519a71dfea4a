"""The parsers of walk.py's command-line values: ``--param``, ``--push``, ``--node-prefix``,
``--cmd-vel``, ``--param-at``, ``--goal``, ``--goal-at``, ``--garbage-at``.  Each returns the
parsed tuple or raises (``SystemExit`` / ``argparse.ArgumentTypeError``) with one line naming
the flag, the text given and the expected form."""

from __future__ import annotations

import argparse
import math
from typing import Any

from heeltoe_walk.constants import ALIASES, NODES


def parse_value(text: str) -> Any:
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def parse_params(items: list[str]) -> dict[str, dict[str, Any]]:
    """``node.name:=value`` -> {node: {name: value}}; node is sim/planner/controller (or the node name)."""
    out: dict[str, dict[str, Any]] = {k: {} for k in NODES}
    for item in items:
        if ":=" not in item or "." not in item.split(":=", 1)[0]:
            raise SystemExit(f"--param expects node.name:=value, got '{item}'")
        key, value = item.split(":=", 1)
        node, name = key.split(".", 1)
        if node not in ALIASES:
            raise SystemExit(f"--param: unknown node '{node}' (one of {sorted(set(ALIASES))})")
        out[ALIASES[node]][name] = parse_value(value)
    return out


def parse_push(text: str) -> tuple[float, float, float]:
    try:
        t, f = text.split(":", 1)
        fx, fy = (float(v) for v in f.split(","))
        if not (math.isfinite(float(t)) and float(t) >= 0.0 and math.isfinite(fx) and math.isfinite(fy)):
            raise ValueError("not finite or TIME < 0")
        return float(t), fx, fy
    except ValueError as err:
        raise SystemExit(
            f"--push expects TIME:FX,FY (sim time >= 0 [s], force on base_link [N], e.g. 5.5:60,0), got '{text}'"
        ) from err


def parse_prefix(text: str) -> tuple[str, str]:
    """``NODE=CMD`` of ``--node-prefix``."""
    node, sep, cmd = text.partition("=")
    if not sep or ALIASES.get(node.strip()) is None or not cmd.strip():
        raise argparse.ArgumentTypeError(f"--node-prefix '{text}': expected NODE=CMD with NODE one of sim, planner, controller")
    return ALIASES[node.strip()], cmd.strip()


def parse_cmd_vel(text: str) -> tuple[float, float, float, float]:
    """``T:VX,VY,WZ`` -> (t, v_x, v_y, ω_z) [s, m/s, m/s, rad/s], finite, t >= 0."""
    tt, _, rest = text.partition(":")
    try:
        vals = (float(tt), *(float(v) for v in rest.split(",")))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--cmd-vel {text!r}: expected T:VX,VY,WZ numbers") from None
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals) or vals[0] < 0.0:
        raise argparse.ArgumentTypeError(f"--cmd-vel {text!r}: expected T >= 0 and three finite numbers VX,VY,WZ")
    return vals[0], vals[1], vals[2], vals[3]


def parse_param_at(text: str) -> tuple[float, str, str, Any]:
    """``T:node.name:=value`` -> (t, node key, name, value)."""
    tt, _, rest = text.partition(":")
    try:
        t = float(tt)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--param-at {text!r}: expected T:node.name:=value") from None
    if not (math.isfinite(t) and t >= 0.0) or ":=" not in rest or "." not in rest.split(":=", 1)[0]:
        raise argparse.ArgumentTypeError(f"--param-at {text!r}: expected T >= 0 and node.name:=value")
    key, value = rest.split(":=", 1)
    node, name = key.split(".", 1)
    if node not in ALIASES:
        raise argparse.ArgumentTypeError(f"--param-at: unknown node '{node}' (one of {sorted(set(ALIASES))})")
    return t, ALIASES[node], name, parse_value(value)


def parse_sim_time(flag: str, text: str, value: str, form: str, bound: str) -> float:
    """``value`` -> a sim time [s], finite and >= 0; else an error naming ``flag``, the whole
    ``text``, the expected ``form`` (not a number) or ``bound`` (out of range)."""
    try:
        t = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{flag} {text!r}: expected {form}") from None
    if not (math.isfinite(t) and t >= 0.0):
        raise argparse.ArgumentTypeError(f"{flag} {text!r}: expected {bound}")
    return t


def parse_goal_at(text: str) -> tuple[float, float, float, float]:
    """``T:X,Y,YAW`` -> (t, x, y, yaw), finite, t >= 0."""
    tt, _, rest = text.partition(":")
    t = parse_sim_time("--goal-at", text, tt, "T:X,Y,YAW", "T >= 0")
    return (t, *parse_goal(rest))


def parse_garbage_at(text: str) -> float:
    """``T`` -> t [s], finite, >= 0."""
    return parse_sim_time("--garbage-at", text, text, "a time T [s]", "a finite T >= 0")


def parse_goal(text: str) -> tuple[float, float, float]:
    """``X,Y,YAW`` -> (x, y, yaw) [m, m, rad], finite."""
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--goal {text!r}: expected X,Y,YAW numbers") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"--goal {text!r}: expected three finite numbers X,Y,YAW")
    return vals[0], vals[1], vals[2]


def parse_assignments(items: list[str]) -> dict[str, Any]:
    """``field=value`` items (tools' ``--plan`` / ``--ctrl``) -> {field: :func:`parse_value`}."""
    out: dict[str, Any] = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key] = parse_value(value)
    return out
