"""Every heeltoe package declares in its package.xml each other heeltoe package its code imports
(colcon orders the build and `rosdep` installs from these declarations)."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").is_file())
IMPORT = re.compile(r"^\s*(?:from|import)\s+(heeltoe_[a-z_]+)", re.MULTILINE)


@pytest.mark.parametrize("pkg", PACKAGES)
def test_imported_heeltoe_packages_are_declared(pkg: str) -> None:
    """The heeltoe packages imported by `pkg`'s modules are all <depend>/<exec_depend>s of its package.xml."""
    imported = {m for f in (SRC / pkg / pkg).rglob("*.py") for m in IMPORT.findall(f.read_text())} - {pkg}
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    declared = {e.text for tag in ("depend", "exec_depend") for e in root.iter(tag)}
    assert imported <= declared, f"{pkg}/package.xml lacks {sorted(imported - declared)}"


def test_every_package_is_checked() -> None:
    """The six packages are found (the parametrised test above is not vacuous)."""
    expected = {"heeltoe_model", "heeltoe_msgs_py", "heeltoe_planner", "heeltoe_controller", "heeltoe_sim", "heeltoe_walk"}
    assert expected <= set(PACKAGES)
