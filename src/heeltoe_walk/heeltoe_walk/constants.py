"""The nodes walk.py starts, their parameter files, and the walk's timing constants (import them,
never parse them: ``from heeltoe_walk.constants import SETTLE_S``)."""

from __future__ import annotations

from pathlib import Path


def _source_root() -> Path:
    """The repository (``config/``, ``tools/``): the source tree this package is installed from
    (editable install, ``make venv``), else the installed share directory's parent."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "config" / "sim.yaml").is_file():
            return parent
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("heeltoe_walk"))
    except Exception:  # noqa: BLE001 - any lookup failure: the source layout's guess
        return here.parents[3]


ROOT = _source_root()
CONFIG = ROOT / "config"

# key -> (executable, node name, parameter file)
NODES = {
    "sim": ("sim_node", "heeltoe_sim", CONFIG / "sim.yaml"),
    "planner": ("planner_node", "heeltoe_planner", CONFIG / "planner.yaml"),
    "controller": ("controller_node", "heeltoe_controller", CONFIG / "controller.yaml"),
}
ALIASES = {"sim": "sim", "heeltoe_sim": "sim", "planner": "planner", "heeltoe_planner": "planner",
           "controller": "controller", "heeltoe_controller": "controller"}

SETTLE_S = 3.0  # [s] sim time the robot holds the plan's first pose before the walk starts
NODE_STOP_TIMEOUT_S = 5.0  # [s] wall: SIGINT, this long, SIGTERM, this long, SIGKILL (2 s: the sim was -9'd on a slow machine)
FALL_LINGER_S = 1.0  # [s] wall: after a fall, the nodes keep running this long before walk.py stops them
RECORD_WAIT_TOPICS = ("/joint_states", "/heeltoe_sim/odom", "/l_ankle_ft/wrench", "/r_ankle_ft/wrench",
                      "/joint_commands", "/heeltoe_controller/zmp_measured", "/heeltoe_controller/zmp_reference")
CMD_VEL_END_S = 1.0  # [s] --cmd-vel: the run ends once the robot is at rest (DONE) this long after the last command
RECORD_MARGIN_S = 0.2  # [s] sim time recorded past the plan's end before the nodes are stopped
