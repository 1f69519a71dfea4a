"""The controller tick's outputs over an in-process closed-loop walk (issue #13 item 3): the
fingerprint that ``test_tick_fingerprint.py`` compares the optimised tick against.

``record(source)`` walks table 7.1 (4 steps) with the ``config/controller.yaml`` walk aids on, in the
ideal three-mass world, with the given trunk state source, and returns every per-tick output of N_TICKS ticks as
arrays. ``python test/heeltoe_controller/tick_fingerprint.py`` rewrites
``data/tick_fingerprint.npz`` (done once, with the code before the tick optimisation, commit
f15d7fc = 48d9bf4's controller core).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

DATA = Path(__file__).parent / "data" / "tick_fingerprint.npz"
T_START = 1.2  # [s] after the 1 s approach
N_TICKS = 1400  # 7 s: approach, the 4-step walk (or its fall: the ideal world is no estimator's world) and DONE
SOURCES = ("estimator", "odom", "kinematics")
# config/controller.yaml's controller parameters (the default walk's), ROS-only keys left out
WALK_CONFIG: dict[str, Any] = dict(
    zmp_feedback=True, zmp_filter_time=0.05, zmp_feedback_gain=0.3, plan_zmp_model="three_mass",
    force_control_gain=4.0e-5, force_control_time=1.0, force_control_limit=0.01,
    swing_foot_feedback=True, swing_fade_time=0.4, zmp_edge_margin=0.02, touchdown_adaptation=True,
    ankle_damping=1000.0, ankle_roll_damping=500.0, ankle_damping_time=1.0, approach_time=1.0,
    zmp_delay_ticks=1,
)


def record(source: str) -> dict[str, np.ndarray]:
    from heeltoe_controller.controller import PreviewController
    from heeltoe_controller.controller_config import ControllerConfig
    from heeltoe_controller.ideal_model import IdealThreeMassWorld
    from heeltoe_controller.reference import ReferenceTrajectory
    from heeltoe_model.kinematics import RobotKinematics
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.plan import make_plan

    robot = load_robot()
    kin = RobotKinematics(robot)
    plan = make_plan(WalkParams(n_steps=4), robot, whole_body=False, kinematics=kin)
    ref = ReferenceTrajectory.from_plan(plan, robot, kin)
    cfg = ControllerConfig(trunk_state_source=source, **WALK_CONFIG)
    ctrl = PreviewController(robot, ref, cfg, kin)
    world = IdealThreeMassWorld(robot, ref, cfg.dt)
    obs = world.reset()
    world.start_walk(T_START)
    cols: dict[str, list[Any]] = {k: [] for k in (
        "q", "dq", "zmp_meas", "zmp_ref", "zmp_err", "zmp_model", "state", "trunk_pos", "trunk_vel",
        "corr", "tick", "p_est", "X", "u", "fz", "stats")}
    nan2 = np.full(2, np.nan)
    started = False
    for _ in range(N_TICKS):
        if not started and obs.t >= T_START - 1e-9:
            ctrl.start(obs.t)
            started = True
        out = ctrl.update(obs, obs.t)
        cols["q"].append(out.command.position.copy())
        cols["dq"].append(out.command.velocity.copy())
        cols["zmp_meas"].append(nan2 if out.zmp_measured is None else out.zmp_measured.copy())
        cols["zmp_ref"].append(out.zmp_reference.copy())
        cols["zmp_err"].append(nan2 if out.zmp_error is None else out.zmp_error.copy())
        cols["zmp_model"].append(np.asarray(out.zmp_model, dtype=float).copy())
        cols["state"].append(out.state)
        cols["trunk_pos"].append(out.trunk_command.position.copy())
        cols["trunk_vel"].append(out.trunk_command.velocity.copy())
        cols["corr"].append(out.trunk_command.correction.copy())
        cols["tick"].append(out.tick)
        pe = out.trunk_position_estimate
        cols["p_est"].append(np.full(3, np.nan) if pe is None else np.asarray(pe, dtype=float).copy())
        cols["X"].append(np.asarray(ctrl.law.X, dtype=float).copy())
        cols["u"].append(np.asarray(ctrl.law.u, dtype=float).copy())
        cols["fz"].append(ctrl.foot_forces)
        s = ctrl.stats
        cols["stats"].append((s.ticks, s.invalid_observations, s.missed_ticks, s.ik_saturations,
                              s.zmp_undefined, s.saturated_corrections))
        obs = world.step(out.command)
    res = {k: np.asarray(v) for k, v in cols.items()}
    res["state"] = np.asarray(cols["state"], dtype=str)
    return res


if __name__ == "__main__":
    arrays = {}
    for src in SOURCES:
        for k, v in record(src).items():
            arrays[f"{src}.{k}"] = v
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **arrays)
    print(DATA, DATA.stat().st_size, "bytes;", {s: len(arrays[f"{s}.tick"]) for s in SOURCES})
