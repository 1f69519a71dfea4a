"""The package layering, read from the sources' ASTs (nothing is imported):

* heeltoe_model is ROS-free: no module imports rclpy, a message or service package, rosidl, or
  another heeltoe package (the planner, controller, sim and contract build on it, not it on them);
* the controller does not import the planner (both use the shared model instead) and does not
  declare it in its package.xml.
"""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
# rclpy and the message / service / interface packages (the ROS runtime and its types);
# ament_index_python (a file lookup in the install tree) is allowed: robot.py asks it for its
# share directory when it is installed, inside a try
ROS_ROOTS = {"rclpy", "rclpy_message_converter", "rosidl_runtime_py", "rosidl_parser", "launch", "launch_ros", "rosbag2_py"}
ROS_SUFFIXES = ("_msgs", "_srvs", "_interfaces")


def imported_roots(path: Path) -> set[str]:
    """The top-level package of every ``import x.y`` / ``from x.y import z`` in ``path`` (at any depth:
    function-local imports count too)."""
    roots: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


def sources(pkg: str) -> list[Path]:
    files = sorted((SRC / pkg / pkg).rglob("*.py"))
    assert files, f"no sources under {SRC / pkg / pkg}"
    return files


def is_ros(root: str) -> bool:
    return root in ROS_ROOTS or root.endswith(ROS_SUFFIXES)


@pytest.mark.parametrize("path", sources("heeltoe_model"), ids=lambda p: p.name)
def test_model_is_ros_free(path: Path) -> None:
    """No heeltoe_model module imports rclpy, a message package or another heeltoe package."""
    roots = imported_roots(path)
    ros = sorted(r for r in roots if is_ros(r))
    assert not ros, f"{path.relative_to(SRC)} imports ROS packages {ros}"
    heeltoe = sorted(r for r in roots if r.startswith("heeltoe_") and r != "heeltoe_model")
    assert not heeltoe, f"{path.relative_to(SRC)} imports {heeltoe}: the model layer depends on no other heeltoe package"


@pytest.mark.parametrize("path", sources("heeltoe_controller"), ids=lambda p: p.relative_to(SRC).as_posix())
def test_controller_does_not_import_the_planner(path: Path) -> None:
    """The controller uses heeltoe_model for kinematics, IK, footsteps and walk parameters."""
    assert "heeltoe_planner" not in imported_roots(path), f"{path.relative_to(SRC)} imports heeltoe_planner"


def test_controller_does_not_depend_on_the_planner() -> None:
    root = ET.parse(SRC / "heeltoe_controller" / "package.xml").getroot()
    deps = {e.text for tag in ("depend", "exec_depend", "build_depend") for e in root.iter(tag)}
    assert "heeltoe_planner" not in deps
    assert "heeltoe_model" in deps


def test_model_declares_no_ros_dependency() -> None:
    root = ET.parse(SRC / "heeltoe_model" / "package.xml").getroot()
    deps = {e.text or "" for tag in ("depend", "exec_depend", "build_depend") for e in root.iter(tag)}
    assert not {d for d in deps if is_ros(d)}, deps
    assert not {d for d in deps if d.startswith("heeltoe_")}, deps


def test_checker_sees_imports(tmp_path: Path) -> None:
    """The AST check finds top-level, aliased and function-local imports (it is not vacuous)."""
    f = tmp_path / "m.py"
    f.write_text(
        "import numpy as np\nfrom rclpy.node import Node\n\n"
        "def f():\n    from heeltoe_planner.gait import Gait\n    import std_msgs.msg\n"
    )
    roots = imported_roots(f)
    assert {"numpy", "rclpy", "heeltoe_planner", "std_msgs"} <= roots
    assert is_ros("rclpy") and is_ros("std_msgs") and is_ros("std_srvs") and is_ros("builtin_interfaces")
    assert not is_ros("numpy") and not is_ros("pinocchio")
