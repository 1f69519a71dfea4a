"""One walk's result (:class:`WalkResult`), its failure (:class:`WalkFailed`) and the one
diagnostic the phases count episodes by (no ROS here; the state the phases share while walking is
:class:`heeltoe_walk.ros.walk.Walk`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


class WalkFailed(RuntimeError):
    """The walk did not succeed; the message is the one-line reason."""


@dataclass
class WalkResult:
    label: str
    ok: bool
    reason: str
    run_dir: Path
    bag: Path | None
    wall_s: float
    sim_s: float
    params: dict[str, dict[str, Any]]
    final_state: str
    controller_diag: dict[str, str] = field(default_factory=dict)
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    effective: dict[str, dict[str, Any]] = field(default_factory=dict)  # yaml defaults + overrides
    actual: dict[str, dict[str, Any]] = field(default_factory=dict)  # read back from the running nodes
    actual_error: str = ""  # why a node's parameters could not be read back
    online: dict[str, Any] = field(default_factory=dict)  # --cmd-vel: the commands, final pose, updates
    phases: dict[str, float] = field(default_factory=dict)  # wall seconds of each phase of the run


def time_resets(v: dict[str, str]) -> int:
    """The controller's ``time_resets`` diagnostic (episodes it has seen start), 0 if absent."""
    from heeltoe_msgs_py import diagnostics as dg

    try:
        return int(float(v.get(dg.TIME_RESETS, "0")))
    except ValueError:
        return 0
