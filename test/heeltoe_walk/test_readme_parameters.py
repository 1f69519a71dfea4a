"""The README's parameter table is the nodes' own: every parameter a node declares is listed with
the default it declares, every tuned value of ``config/*.yaml`` that differs from it is given as
"(yaml: ...)", and no row names a parameter that does not exist (issue #12: one source of truth).

A row is ``| node | `a` / `b` | default_a / default_b (yaml: tuned_a / tuned_b) | ... |``; a single
default (or yaml value) stands for every name of the row.  Other parentheses of the default cell
(units such as ``m/(N s)``, "walk.py: ..." or "nominal ..." notes) are kept or ignored as text.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
NODES = ("planner", "controller", "sim")
EVERY = "every node"
ROS_OWN = ("use_sim_time", "start_type_description_service")  # rclpy's, not heeltoe's
NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?", re.I)
NOTE = re.compile(r"\((yaml|walk\.py|nominal|robot\.yaml)[^()]*\)")


def _per_name(cell: str, names: list[str], line: str) -> list[str]:
    parts = [p.strip() for p in cell.split(" / ")]
    if len(parts) == 1:
        parts *= len(names)
    assert len(parts) == len(names), f"README row: {len(names)} names but {len(parts)} values: {line}"
    return parts


def readme_rows(text: str) -> dict[tuple[str, str], tuple[str, str | None]]:
    """(node, name) -> (default text, yaml text or None) of every parameter row."""
    rows: dict[tuple[str, str], tuple[str, str | None]] = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 5 or cells[0] not in (*NODES, EVERY):
            continue
        names = re.findall(r"`([a-z_0-9]+)`", cells[1])
        yaml_note = re.search(r"\(yaml:\s*([^()]*)\)", cells[2])
        defaults = _per_name(NOTE.sub("", cells[2]).strip(), names, line)
        tuned = _per_name(yaml_note.group(1).strip(), names, line) if yaml_note else [None] * len(names)
        for name, d, y in zip(names, defaults, tuned):
            rows[(cells[0], name)] = (d, y)
    return rows


def same(text: str, value: Any) -> bool:
    """Whether the table's text states ``value`` (a bool, number or string; units after a number ignored)."""
    if isinstance(value, bool):
        return text.lower() == str(value).lower()
    if isinstance(value, (int, float)):
        m = NUMBER.match(text)
        return m is not None and math.isclose(float(m.group(0)), float(value), rel_tol=1e-9, abs_tol=0.0)
    if str(value).endswith(".yaml") or value == "":  # robot_config: the absolute path of config/robot.yaml
        return value == "" or str(value).endswith(text)
    return text == str(value)


def yaml_values(node: str) -> dict[str, Any]:
    from heeltoe_walk.parameters import load_yaml_params

    return load_yaml_params(ROOT / "config" / f"{node}.yaml", f"heeltoe_{node}")


@pytest.fixture(scope="module")
def declared() -> dict[str, dict[str, Any]]:
    from heeltoe_controller.node import parameter_defaults as controller
    from heeltoe_planner.node import parameter_defaults as planner
    from heeltoe_sim.node import parameter_defaults as sim

    return {"planner": planner(), "controller": controller(), "sim": sim()}


@pytest.fixture(scope="module")
def rows() -> dict[tuple[str, str], tuple[str, str | None]]:
    return readme_rows((ROOT / "README.md").read_text())


def _row(rows: dict[tuple[str, str], tuple[str, str | None]], node: str, name: str) -> tuple[str, str | None] | None:
    return rows.get((node, name), rows.get((EVERY, name)))


@pytest.mark.parametrize("node", NODES)
def test_every_declared_parameter_is_listed_with_its_default(node: str, declared: Any, rows: Any) -> None:
    problems = []
    for name, value in declared[node].items():
        if name in ROS_OWN:
            continue
        row = _row(rows, node, name)
        if row is None:
            problems.append(f"{name} (default {value!r}) is not in the README's parameter table")
        elif not same(row[0], value):
            problems.append(f"{name}: README says {row[0]!r}, the node declares {value!r}")
    assert not problems, f"{node}: " + "; ".join(problems)


@pytest.mark.parametrize("node", NODES)
def test_tuned_yaml_values_are_given(node: str, declared: Any, rows: Any) -> None:
    problems = []
    for name, value in yaml_values(node).items():
        row = _row(rows, node, name)
        if row is None or name not in declared[node] or same(row[0], value):
            continue  # an unlisted or undeclared name fails elsewhere; the yaml repeats the default
        if row[1] is None or not same(row[1], value):
            problems.append(f"{name}: config/{node}.yaml tunes it to {value!r}, README says (yaml: {row[1]})")
    assert not problems, f"{node}: " + "; ".join(problems)


def test_no_row_names_an_undeclared_parameter(declared: Any, rows: Any) -> None:
    stale = [f"{node}.{name}" for node, name in rows
             if (node == EVERY and not all(name in declared[n] for n in NODES))
             or (node != EVERY and name not in declared[node])]
    assert not stale, f"README rows of parameters no node declares: {stale}"


def test_the_parser_reads_every_row_form() -> None:
    text = "\n".join([
        "| planner | `a` / `b` | 0.7 / 0.8 s | x | y |",
        "| controller | `g` / `h` | 0 m/(N s) / 0.05 s (yaml: 4e-5 / 1.0) | x | y |",
        "| sim | `c` / `d` | 0 (nominal 0.5 N / 2 N) | x | y |",
        "| sim | `e` | 0.55 m (walk.py: `trunk_height`) | x | y |",
    ])
    r = readme_rows(text)
    assert r[("planner", "a")] == ("0.7", None) and r[("planner", "b")] == ("0.8 s", None)
    assert r[("controller", "g")] == ("0 m/(N s)", "4e-5") and r[("controller", "h")] == ("0.05 s", "1.0")
    assert r[("sim", "c")] == ("0", None) == r[("sim", "d")]
    assert r[("sim", "e")] == ("0.55 m", None)
    assert same("0 m/(N s)", 0.0) and same("1e6 N/m", 1e6) and not same("0.5", 0.6)
    assert same("true", True) and not same("false", True) and same("dare", "dare")
