"""Turning benchmark (issue #14 foundation): footstep plans with yaw walked in process.

Each case is planned by :func:`heeltoe_planner.turning.plan_footsteps` (3 whole-body passes)
from the command generators of :mod:`heeltoe_planner.commands` and walked by the controller
core on the PyBullet backend through :func:`heeltoe_walk.episode.in_process_walk` (the same tick protocol as the
lockstep nodes, no ROS; the nodes do not take footstep plans yet).  Cases: ``turn90`` (goal
(0, 0, 90°): turn in place), ``curve`` (v_x 0.4 m/s, ω_z 0.2 rad/s for 6 steps, then rest),
``side`` (v_y 0.1 m/s for 5 steps: 0.5 m to the left), ``goal`` (goal (1, 1, 90°)).

Figures per case ``turning.<case>.*``: ``plan_ms``, ``steps``, ``fell`` (0/1), ``zmp_rms_x_mm`` /
``_y_mm`` (measured vs reference ZMP while walking), ``zmp_in_polygon_pct`` (measured ZMP inside
the ACTUAL support polygon: the hull of the loaded feet's contact regions, as the sim's metrics
compute it), ``foot_pitch_err_deg`` (largest |actual - planned| heel-strike / toe-off pitch,
:func:`heeltoe_walk.metrics.foot_events` on both), ``final_pos_err_cm``
(base_link vs the plan's last trunk position), ``final_heading_err_deg`` (base_link yaw vs the
footsteps' final heading).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from heeltoe_walk.constants import SETTLE_S  # walk.py's settle time, one source
from heeltoe_walk.episode import EpisodeResult, in_process_walk


def _steps(case: str, robot: Any) -> list[Any]:
    from heeltoe_model.footstep import LEFT, RIGHT
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.commands import goal_footsteps, velocity_footsteps
    from heeltoe_planner.turning import stand_feet

    p = WalkParams()
    feet = stand_feet(p)
    if case == "turn90":
        return goal_footsteps(feet, LEFT, (0.0, 0.0, 0.5 * math.pi), p, robot=robot)
    if case == "curve":
        return velocity_footsteps(feet, RIGHT, (0.4, 0.0, 0.2), p, 6, then_rest=True, robot=robot)
    if case == "side":
        return velocity_footsteps(feet, LEFT, (0.0, 0.1, 0.0), p, 5, then_rest=True, robot=robot)
    return goal_footsteps(feet, RIGHT, (1.0, 1.0, 0.5 * math.pi), p, robot=robot)


def _feet_figures(r: EpisodeResult, plan: Any, robot: Any) -> dict[str, float]:
    """ZMP in the actual support polygon and heel-strike / toe-off pitch errors of one walk."""
    from heeltoe_msgs_py.contract import SIDES
    from heeltoe_walk.metrics import (
        CONTACT_FORCE_N,
        CONTACT_HEIGHT_M,
        EVENT_WINDOW_S,
        FootKinematics,
        contact_region,
        convex_hull,
        foot_events,
        polygon_signed_distance,
        sole_pitch,
    )

    trace = r.trace
    kin = FootKinematics(robot)
    t = np.array([obs.t for _, obs, _ in trace])
    q = np.array([obs.q for _, obs, _ in trace])
    bp = np.array([obs.base_position for _, obs, _ in trace])
    bq = np.array([obs.base_orientation for _, obs, _ in trace])
    fz = {"l_": np.array([obs.wrench_l.force[2] for _, obs, _ in trace]),
          "r_": np.array([obs.wrench_r.force[2] for _, obs, _ in trace])}
    soles = kin.soles(bp, bq, q)
    contact = {s: fz[s] > CONTACT_FORCE_N for s in SIDES}
    corners = {s: kin.corners(*soles[s]) for s in SIDES}
    zmp = {float(row[0]): row[2:4] for row in r.rows}
    inside = []
    for k, tk in enumerate(t):
        if float(tk) not in zmp:
            continue
        pts = [contact_region(corners[s][k]) for s in SIDES if contact[s][k]]
        if pts:
            inside.append(polygon_signed_distance(zmp[float(tk)], convex_hull(np.concatenate(pts))) <= 0.0)  # < 0 inside
    # planned events: the plan's soles (plan time + the walk's start)
    t0 = float(t[0]) if t.size else SETTLE_S
    errs = []
    for s in SIDES:
        act = foot_events(t, contact[s], sole_pitch(soles[s][1]))
        ps = plan.sole[s]
        c, sn = np.cos(ps[:, 3]), np.sin(ps[:, 3])
        low = np.minimum(ps[:, 2] - robot.heel_offset * sn, ps[:, 2] - robot.toe_offset * sn)
        pln = foot_events(plan.t + t0, low <= CONTACT_HEIGHT_M, np.arctan2(sn, c))
        for kind in ("heel_strike", "toe_off"):
            for p in pln[kind]:
                near = [a["angle_deg"] for a in act[kind] if abs(a["t"] - p["t"]) <= EVENT_WINDOW_S]
                errs.append((max(near) if near else 0.0) - p["angle_deg"])
    return {
        "zmp_in_polygon_pct": round(100.0 * float(np.mean(inside)), 1) if inside else float("nan"),
        "foot_pitch_err_deg": round(float(np.max(np.abs(errs))), 2) if errs else 0.0,
        "foot_events": len(errs),
    }


def run() -> dict[str, Any]:
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_planner.commands import body_pose
    from heeltoe_planner.turning import plan_footsteps

    robot = load_robot()
    out: dict[str, Any] = {}
    for case in ("turn90", "curve", "side", "goal"):
        steps = _steps(case, robot)
        t0 = time.perf_counter()
        plan = plan_footsteps(steps, WalkParams(), robot, whole_body_iterations=3)
        key = f"turning.{case}"
        out[f"{key}.plan_ms"] = round(1e3 * (time.perf_counter() - t0), 1)
        out[f"{key}.steps"] = len(steps)
        r = in_process_walk(plan)
        out[f"{key}.fell"] = int(r.fell_at is not None)
        out[f"{key}.zmp_rms_x_mm"], out[f"{key}.zmp_rms_y_mm"] = r.figures["zmp_rms_mm"]
        out.update({f"{key}.{k}": v for k, v in _feet_figures(r, plan, robot).items()})
        out[f"{key}.final_pos_err_cm"] = r.figures["final_err_cm"]
        obs = r.trace[-1][1]
        qx, qy, qz, qw = obs.base_orientation
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        goal_yaw = body_pose(plan.gait.phases[-1].feet)[2]
        out[f"{key}.final_heading_err_deg"] = round(math.degrees(abs(math.remainder(yaw - goal_yaw, 2 * math.pi))), 2)
    return out
