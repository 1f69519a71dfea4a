"""One process' controller tick timing (``bench_controller`` runs it on this tree and on the
baseline commit's, alternating; it imports only the heeltoe packages, so ``PYTHONPATH`` picks the
tree).  Prints one JSON line: the tick's wall-clock p50/p99 [µs] over the table 7.1 walk in the
ideal three-mass world, for the bench's configuration (``bench``: ``controller.tick_us_*``) and
for the default walk's (``walk``: config/controller.yaml's aids, ``trunk_state_source =
estimator``; the estimator's own cost ``estimator_us_p50`` / ``_p99``); ``*_cpu_*`` the same
ticks' CPU time (``time.thread_time``, without the preemption of a loaded machine)."""

from __future__ import annotations

import gc
import json
import sys
import time
from typing import Any

import numpy as np

# config/controller.yaml's controller parameters, ROS-only keys left out (the ideal world: three-mass ZMP, one tick late)
WALK_CONFIG: dict[str, Any] = dict(
    zmp_feedback=True, zmp_filter_time=0.05, zmp_feedback_gain=0.3, plan_zmp_model="three_mass",
    force_control_gain=4.0e-5, force_control_time=1.0, force_control_limit=0.01,
    swing_foot_feedback=True, swing_fade_time=0.4, zmp_edge_margin=0.02, touchdown_adaptation=True,
    ankle_damping=1000.0, ankle_roll_damping=500.0, ankle_damping_time=1.0, zmp_delay_ticks=1,
    trunk_state_source="estimator",
)


def _walk(robot: Any, ref: Any, kin: Any, cfg: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from heeltoe_controller.controller import PreviewController
    from heeltoe_controller.ideal_model import IdealThreeMassWorld

    ctrl = PreviewController(robot, ref, cfg, kin)
    world = IdealThreeMassWorld(robot, ref, cfg.dt)
    obs = world.reset()
    world.start_walk(0.0)
    ctrl.start(obs.t)
    tick, cpu, est = [], [], []
    clock, cpu_clock = time.perf_counter, time.thread_time
    gc.collect()
    for _ in range(ref_ticks(ref, cfg.dt)):
        c0 = cpu_clock()
        tic = clock()
        out = ctrl.update(obs, obs.t)
        tick.append(clock() - tic)
        cpu.append(cpu_clock() - c0)
        if ctrl.estimator is not None:
            est.append(ctrl.estimator.last_us)
        if out.state != "WALKING":
            break
        obs = world.step(out.command)
    return 1e6 * np.asarray(tick), 1e6 * np.asarray(cpu), np.asarray(est)


def ref_ticks(ref: Any, dt: float) -> int:
    return int(round(float(ref.duration) / dt)) + 1


def main() -> None:
    from heeltoe_controller.reference import ReferenceTrajectory
    from heeltoe_planner.plan import make_plan

    try:  # this tree (since the redesign, stop 25)
        from heeltoe_controller.controller_config import ControllerConfig
        from heeltoe_model.kinematics import RobotKinematics
        from heeltoe_model.robot import load_robot
        from heeltoe_model.walk_params import WalkParams
    except ImportError:  # the baseline commit's module layout
        from heeltoe_controller.controller import ControllerConfig
        from heeltoe_msgs_py.robot import load_robot  # type: ignore
        from heeltoe_planner.kinematics import RobotKinematics  # type: ignore
        from heeltoe_planner.params import WalkParams  # type: ignore

    robot = load_robot()
    kin = RobotKinematics(robot)
    plan = make_plan(WalkParams(), robot, whole_body=False, kinematics=kin)
    ref = ReferenceTrajectory.from_plan(plan, robot, kin)
    res: dict[str, float] = {}
    for name, cfg in (("bench", ControllerConfig(zmp_delay_ticks=1, plan_zmp_model="three_mass")),
                      ("walk", ControllerConfig(**WALK_CONFIG))):
        us, cpu, est = _walk(robot, ref, kin, cfg)
        res[f"{name}_p50"] = float(np.percentile(us, 50))
        res[f"{name}_p99"] = float(np.percentile(us, 99))
        res[f"{name}_cpu_p50"] = float(np.percentile(cpu, 50))
        res[f"{name}_cpu_p99"] = float(np.percentile(cpu, 99))
        res[f"{name}_ticks"] = float(us.size)
        if est.size:
            res["estimator_us_p50"] = float(np.percentile(est, 50))
            res["estimator_us_p99"] = float(np.percentile(est, 99))
    json.dump(res, sys.stdout)
    print()


if __name__ == "__main__":
    main()
