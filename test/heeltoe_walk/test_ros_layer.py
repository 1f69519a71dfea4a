"""The two layers (architecture): only the ROS adapters import rclpy -- each package's node.py,
heeltoe_msgs_py's node life cycle (base_node.py) and heeltoe_walk's ``ros/`` subpackage (the graph
probe, the recorder, the walk's phases); heeltoe_walk's core (metrics, report, render, bag,
processes, orchestration helpers) imports no message package either."""

from __future__ import annotations

import re
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src"
RCLPY = re.compile(r"^\s*(import rclpy|from rclpy)", re.M)
MESSAGES = re.compile(r"^\s*(?:import|from)\s+(\w+_msgs|\w+_srvs|rcl_interfaces|builtin_interfaces)\b", re.M)
ADAPTER_NAMES = {"node.py", "base_node.py", "lean_loop.py"}
WALK = SRC / "heeltoe_walk" / "heeltoe_walk"


def _modules() -> list[Path]:
    return sorted(SRC.glob("heeltoe_*/heeltoe_*/**/*.py"))


def _is_adapter(path: Path) -> bool:
    return path.name in ADAPTER_NAMES or (WALK / "ros") in path.parents


def test_the_pure_cores_never_import_rclpy() -> None:
    """No module outside the adapters imports rclpy."""
    offenders = [str(f.relative_to(SRC)) for f in _modules() if not _is_adapter(f) and RCLPY.search(f.read_text())]
    assert not offenders, offenders


def test_the_walk_core_imports_no_message_package() -> None:
    """heeltoe_walk's core modules import no message or service package (those live in ``ros/``)."""
    core = [f for f in sorted(WALK.rglob("*.py")) if not _is_adapter(f)]
    assert len(core) > 20  # the metrics, report, bag, ... are found (not vacuous)
    offenders = {str(f.relative_to(SRC)): MESSAGES.findall(f.read_text()) for f in core}
    assert not {k: v for k, v in offenders.items() if v}


def test_the_adapters_are_found() -> None:
    """The walk's adapters exist where the rule above expects them."""
    assert {"probe.py", "recorder.py", "run.py", "walk.py"} <= {f.name for f in (WALK / "ros").glob("*.py")}


# the message adapters: conversions between messages and arrays (they import message packages,
# never rclpy's node API); everything else of every package is ROS-free
MESSAGE_ADAPTERS = {
    "heeltoe_msgs_py/heeltoe_msgs_py/conversions.py",
    "heeltoe_msgs_py/heeltoe_msgs_py/plan_messages.py",
    "heeltoe_planner/heeltoe_planner/plan_topics.py",
}


def test_no_core_module_of_any_package_imports_a_message_package() -> None:
    """Outside the adapters (node.py, base_node.py, heeltoe_walk/ros/) and the three message
    adapters, no module of any package imports rclpy or a message package (also not lazily)."""
    cores = [f for f in _modules() if not _is_adapter(f) and str(f.relative_to(SRC)) not in MESSAGE_ADAPTERS]
    assert len(cores) > 100  # every package's modules are found (not vacuous)
    offenders = {str(f.relative_to(SRC)): MESSAGES.findall(f.read_text()) + RCLPY.findall(f.read_text())
                 for f in cores}
    assert not {k: v for k, v in offenders.items() if v}
    for name in MESSAGE_ADAPTERS:
        assert not RCLPY.search((SRC / name).read_text()), f"{name} imports rclpy"
