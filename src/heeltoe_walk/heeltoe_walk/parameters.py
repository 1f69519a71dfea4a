"""The parameters a walk runs with: the nodes' ``config/*.yaml``, the names each node declares,
the up-front refusal of undeclared names, ``--profile``, the couplings walk.py keeps consistent
and the length of the walk the planner will plan."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from heeltoe_walk.constants import CONFIG, NODES, SETTLE_S


def load_yaml_params(path: Path, node_name: str) -> dict[str, Any]:
    import yaml

    data = yaml.safe_load(path.read_text()) or {}
    return dict((data.get(node_name) or {}).get("ros__parameters") or {})


def declared_parameter_names() -> dict[str, tuple[str, ...]]:
    """Every parameter name of each node (key of NODES), from the nodes' own declarations."""
    from heeltoe_controller.node import parameter_names as controller_names
    from heeltoe_planner.node import parameter_names as planner_names

    # pybullet writes its build-time banner to stderr (fd 2) when the sim node's module loads it
    sys.stderr.flush()
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        from heeltoe_sim.node import parameter_names as sim_names
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return {"sim": sim_names(), "planner": planner_names(), "controller": controller_names()}


def unknown_parameters(params: dict[str, dict[str, Any]], declared: dict[str, tuple[str, ...]] | None = None) -> str:
    """One line naming every parameter of ``params`` ({node: {name: value}}) and of the nodes'
    ``config/*.yaml`` that its node does not declare, with the closest declared names; "" if none."""
    from heeltoe_msgs_py.parameter_names import unknown_parameter_reason

    declared = declared_parameter_names() if declared is None else declared
    reasons = []
    for key, (_, node_name, yaml_path) in NODES.items():
        for name in load_yaml_params(yaml_path, node_name):
            if name not in declared[key]:
                reasons.append(f"{yaml_path.name}: " + unknown_parameter_reason(key, name, declared[key]))
        for name in params.get(key, {}):
            if name not in declared[key]:
                reasons.append(unknown_parameter_reason(key, name, declared[key]))
    return "; ".join(reasons)


def load_profile(name: str) -> dict[str, dict[str, Any]]:
    """config/<name>.yaml as per-node overrides ({"planner": {...}, "controller": {...}, ...})."""
    path = CONFIG / f"{name}.yaml"
    if not path.is_file():
        raise SystemExit(f"--profile {name}: no {path}")
    return {key: load_yaml_params(path, node) for key, (_, node, _) in NODES.items()}


def effective_parameters(args: argparse.Namespace, params: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each node's effective parameters (its yaml + the overrides ``params``) with the couplings
    walk.py keeps consistent; the couplings it sets are added to ``params`` too (what the nodes are
    started with): the sim's control rate and stand height follow the controller and the planner,
    the controller starts itself at SETTLE_S of sim time (autostart: no /start request whose
    wall-clock arrival could make the start tick vary; ``controller.autostart:=false`` calls
    /heeltoe_controller/start instead), --realtime and --gui, and --cmd-vel / --goal start the
    planner without a plan (else the controller could start the fixed walk before the command or
    the goal arrives, and the goal would become an update of it); a walk with online inputs runs
    the lockstep at most at real time (:data:`ONLINE_RATE_LIMIT`)."""
    eff = {k: load_yaml_params(NODES[k][2], NODES[k][1]) for k in NODES}
    for k in NODES:
        eff[k].update(params.get(k, {}))

    def couple(node: str, name: str, value: Any) -> None:
        if name not in params.get(node, {}):
            params.setdefault(node, {})[name] = value
            eff[node][name] = value

    couple("sim", "control_rate_hz", float(eff["controller"].get("rate_hz", 200.0)))
    couple("sim", "stand_height", float(eff["planner"].get("trunk_height", 0.55)))
    couple("controller", "start_delay", SETTLE_S)
    couple("controller", "autostart", True)
    if args.realtime:
        params.setdefault("sim", {})["lockstep"] = False
        eff["sim"]["lockstep"] = False
    if args.gui:
        params.setdefault("sim", {})["gui"] = True
    if getattr(args, "cmd_vel", None) or getattr(args, "goal", None) is not None:
        couple("planner", "initial_plan", False)
    if online_inputs(args):  # the planner answers them in wall time: the sim no faster than real time
        couple("sim", "lockstep_rate_limit", ONLINE_RATE_LIMIT)
    return eff


ONLINE_RATE_LIMIT = 1.0
"""``sim.lockstep_rate_limit`` of a walk with online inputs (issue #13/#14): the planner plans an
update in wall time (0.1-0.3 s in the node) for a step boundary a fixed *sim* time ahead
(``replan_lead_time``; a recovery step 0.1 s), so a lockstep running faster than real time gives
it less time than the robot would; at most real time keeps the budget it has on a robot."""


def online_inputs(args: argparse.Namespace) -> bool:
    """Whether the walk has inputs the planner answers while walking: velocity commands, goals,
    parameter changes, or pushes (which a recovery step answers, issue #15)."""
    return bool(getattr(args, "cmd_vel", None) or getattr(args, "goal", None) is not None
                or getattr(args, "goal_at", None) or getattr(args, "param_at", None) or getattr(args, "push", None))


def walk_length(eff: dict[str, dict[str, Any]], goal: tuple[float, float, float] | None) -> tuple[int, float]:
    """(steps, duration [s]) of the walk the nodes will plan: the planner's ``n_steps``, or with
    ``goal`` the footsteps to it (``eff["planner"]["n_steps"]`` is then set to their count, for the
    metrics; the nodes keep theirs).  Raises ValueError with the planner's own reason when it would
    refuse the goal or the parameters (the node would publish no plan)."""
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import PlanningError, WalkParams
    from heeltoe_planner.plan import make_plan

    pl = eff["planner"]
    try:
        wp = WalkParams(**{k: v for k, v in pl.items() if k in WalkParams.__dataclass_fields__})
    except (PlanningError, TypeError) as err:
        raise ValueError(f"planner refuses the parameters: {err}") from None
    n_steps = wp.n_steps
    if goal is not None:  # --goal: the planner plans the footsteps to it (issue #14); count them here
        from heeltoe_model.footstep import RIGHT
        from heeltoe_planner.commands import goal_footsteps
        from heeltoe_planner.turning import stand_feet

        try:
            n_steps = len(goal_footsteps(stand_feet(wp), RIGHT, goal, wp, robot=load_robot()))
        except PlanningError as err:
            raise ValueError(f"planner refuses the goal: {err}") from None
        pl["n_steps"] = n_steps  # the metrics count the goal's steps (a goal's count may be odd)
    try:
        make_plan(wp, load_robot(), whole_body=False)
    except PlanningError as err:
        raise ValueError(f"planner refuses the parameters: {err}") from None
    return n_steps, float(pl.get("start_time", 0.7)) + n_steps * float(pl.get("step_time", 1.0)) + float(pl.get("end_time", 0.8))
