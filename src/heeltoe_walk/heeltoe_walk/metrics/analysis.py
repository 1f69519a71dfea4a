"""One walk analysed: the walk window, the ground-truth feet and every metric (:class:`WalkAnalysis`).

Phases: window (walk start t0, fall, end of the evaluated window) -> ground-truth feet at the
joint-state ticks -> support polygon per measured-ZMP tick -> ZMP tracking -> feet rotation
(actual and planned events) -> progress (steps, trunk) -> effort -> timing -> acceptance.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from heeltoe_model.robot import RobotParams, load_robot
from heeltoe_msgs_py import diagnostics as dg
from heeltoe_msgs_py.contract import NODE_CONTROLLER, SIDES, TOPIC_JOINT_STATES, TOPIC_ODOM, TOPIC_ZMP_REFERENCE
from heeltoe_walk.metrics.acceptance import acceptance
from heeltoe_walk.metrics.effort import effort
from heeltoe_walk.metrics.estimation import estimation_error
from heeltoe_walk.metrics.foot_kinematics import FootKinematics, sole_pitch, trunk_tilt
from heeltoe_walk.metrics.foot_pitch import foot_events, pitch_summary, planned_feet
from heeltoe_walk.metrics.progress import steps_completed, touchdowns, trunk_progress
from heeltoe_walk.metrics.sampling import nearest_index
from heeltoe_walk.metrics.summary import json_safe
from heeltoe_walk.metrics.support import support_ticks
from heeltoe_walk.metrics.thresholds import (
    CONTACT_FORCE_N,
    CONTACT_HEIGHT_M,
    DEPARTURE_M,
    FALL_HEIGHT_M,
    FALL_TILT_DEG,
    POLYGON_TOLERANCE_M,
    MetricsError,
)
from heeltoe_walk.metrics.timing import timing
from heeltoe_walk.metrics.walk_data import Decoded, WalkData, load_walk_data
from heeltoe_walk.metrics.zmp import tracking_error, zmp_metrics

# thesis table 7.1 (heeltoe_model.walk_params.WalkParams defaults), used when no plan_params
DEFAULT_PLAN = {
    "n_steps": 12,
    "step_length": 0.6,
    "step_time": 1.0,
    "double_support_ratio": 0.1,
    "start_time": 0.7,
    "end_time": 0.8,
    "trunk_height": 0.55,
    "step_width": 0.23,
    "heel_toe": True,
}


@dataclass
class WalkAnalysis:
    """Per-tick ground truth and the metrics of one walk (what the report plots)."""

    data: WalkData
    plan: dict[str, Any]
    t0: float
    t0_source: str
    t_end: float  # end of the evaluated window [s]
    fall_time: float | None
    tilt: np.ndarray  # at odom_t [rad]
    # ground truth at js_t
    sole_pos: dict[str, np.ndarray]
    sole_pitch: dict[str, np.ndarray]
    contact: dict[str, np.ndarray]
    corners: dict[str, np.ndarray]  # (N, 4, 3)
    # per measured ZMP tick inside the window
    zmp_tick_t: np.ndarray
    zmp_margin: np.ndarray  # signed distance to the actual support polygon [m]
    zmp_bounds: np.ndarray  # (N, 4): x_min, x_max, y_min, y_max of the actual polygon
    support_polygons: list[np.ndarray]  # hull per tick
    # plan ground truth (plan time + t0)
    plan_t: np.ndarray
    plan_sole_pos: dict[str, np.ndarray]
    plan_sole_pitch: dict[str, np.ndarray]
    plan_contact: dict[str, np.ndarray]
    events: dict[str, dict[str, list[dict[str, float]]]]
    plan_events: dict[str, dict[str, list[dict[str, float]]]]
    metrics: dict[str, Any]


def _plan_params(plan_params: Mapping[str, Any] | None) -> dict[str, Any]:
    plan = dict(DEFAULT_PLAN)
    try:
        from heeltoe_model.walk_params import WalkParams

        plan.update({k: v for k, v in WalkParams().as_dict().items() if k in plan})
    except ImportError:
        pass
    if plan_params:
        plan.update(dict(plan_params))
    plan["n_steps"] = int(plan["n_steps"])
    plan["duration"] = float(plan["start_time"]) + plan["n_steps"] * float(plan["step_time"]) + float(plan["end_time"])
    return plan


def _walk_start(d: WalkData, plan: Mapping[str, Any]) -> tuple[float, str]:
    if plan.get("walk_start_time") is not None:
        return float(plan["walk_start_time"]), "plan_params"
    for entry in d.diagnostics:
        if NODE_CONTROLLER in entry["name"]:
            state = entry["values"].get(dg.STATE, "")
            if state == "WALKING" or (not state and "WALKING" in entry["message"]):
                return float(entry["t"]), "diagnostics"
    if d.zmp_ref_t.size and d.plan_zmp_t.size:
        dev = np.linalg.norm(d.zmp_ref[:, :2] - d.zmp_ref[0, :2], axis=1) > DEPARTURE_M
        pdev = np.linalg.norm(d.plan_zmp[:, :2] - d.plan_zmp[0, :2], axis=1) > DEPARTURE_M
        if dev.any() and pdev.any():
            return float(d.zmp_ref_t[np.argmax(dev)] - d.plan_zmp_t[np.argmax(pdev)]), "zmp_alignment"
    if d.zmp_ref_t.size:
        return float(d.zmp_ref_t[0]), "first_zmp_reference"
    if d.odom_t.size:
        return float(d.odom_t[0]), "first_odom"
    raise MetricsError(f"no {TOPIC_ODOM.name} and no {TOPIC_ZMP_REFERENCE.name} messages in the bag")


@dataclass
class GroundTruthFeet:
    """The recorded feet at the joint-state ticks (FK of the joint states on the odom base pose)."""

    sole_pos: dict[str, np.ndarray]
    sole_pitch: dict[str, np.ndarray]
    corners: dict[str, np.ndarray]  # (N, 4, 3)
    contact: dict[str, np.ndarray]  # ankle F_z > CONTACT_FORCE_N


def ground_truth_feet(d: WalkData, kin: FootKinematics) -> GroundTruthFeet:
    """Sole poses, pitch, corners and load contact of both feet at ``d.js_t``."""
    io = nearest_index(d.odom_t, d.js_t)
    soles = kin.soles(d.base_pos[io], d.base_quat[io], d.q)
    contact: dict[str, np.ndarray] = {}
    for s in SIDES:
        if d.ft_t.get(s, np.zeros(0)).size:
            contact[s] = d.ft_force[s][nearest_index(d.ft_t[s], d.js_t), 2] > CONTACT_FORCE_N
        else:
            contact[s] = np.zeros(len(d.js_t), dtype=bool)
    return GroundTruthFeet(
        sole_pos={s: soles[s][0] for s in SIDES},
        sole_pitch={s: sole_pitch(soles[s][1]) for s in SIDES},
        corners={s: kin.corners(*soles[s]) for s in SIDES},
        contact=contact,
    )


def _check_data(d: WalkData) -> None:
    if d.odom_t.size == 0:
        raise MetricsError(f"the bag has no {TOPIC_ODOM.name} messages")
    if d.js_t.size == 0:
        raise MetricsError(f"the bag has no usable {TOPIC_JOINT_STATES.name} messages (12 named joints)")


def analyse_walk(
    source: str | os.PathLike[str] | Decoded | WalkData,
    plan_params: Mapping[str, Any] | None = None,
    robot: RobotParams | None = None,
) -> WalkAnalysis:
    """Ground-truth analysis and metrics of one walk (see :mod:`heeltoe_walk.metrics`)."""
    d = source if isinstance(source, WalkData) else load_walk_data(source)
    _check_data(d)
    plan = _plan_params(plan_params)
    robot = robot or load_robot(plan.get("robot_config"))
    kin = FootKinematics(robot)
    have_plan = d.plan_com_t.size > 0
    plan_duration = float(d.plan_com_t[-1]) if have_plan else plan["duration"]

    # window: fall, walk start, end of the evaluated window
    tilt = trunk_tilt(d.base_quat)
    fallen = (np.degrees(tilt) >= FALL_TILT_DEG) | (d.base_pos[:, 2] <= FALL_HEIGHT_M)
    fall_time = float(d.odom_t[np.argmax(fallen)]) if fallen.any() else None
    t0, t0_source = _walk_start(d, plan)
    t_last = float(d.odom_t[-1])
    t_plan_end = t0 + plan_duration
    t_end = min(t_plan_end, t_last if fall_time is None else fall_time)
    t_valid = t_last if fall_time is None else fall_time

    feet = ground_truth_feet(d, kin)
    ticks = support_ticks(d.zmp_meas_t, d.zmp_meas, d.js_t, feet.corners, feet.contact, t0, t_end)
    zmp_err = tracking_error(d, ticks)
    events = {s: foot_events(d.js_t, feet.contact[s], feet.sole_pitch[s]) for s in SIDES}
    pfeet = planned_feet(d, kin, t0)
    pitch_errors, pitch = pitch_summary(events, pfeet.events, t0, t_end)
    pitch_err = float(np.max(np.abs(pitch_errors))) if pitch_errors else None

    metrics: dict[str, Any] = {
        "completed": bool(fall_time is None),
        "recording_covers_plan": bool(t_last >= t_plan_end - 0.05),
        "fell": fall_time is not None,
        "fall_time_s": None if fall_time is None else fall_time - t0,
        "fall_time_sim_s": fall_time,
        "walk_start_sim_s": t0,
        "walk_start_source": t0_source,
        "evaluated_until_s": t_end - t0,
        "plan_duration_s": plan_duration,
        "n_steps": int(plan["n_steps"]),
        "steps_completed": steps_completed(plan, t0, t_valid),
        "touchdowns": touchdowns(d.js_t, feet.contact, feet.sole_pos, float(plan["step_length"]), t_valid),
        **trunk_progress(d, plan, t0, t_plan_end, t_valid),
        "max_trunk_tilt_deg": float(np.degrees(tilt.max())),
        "estimation": estimation_error(d, t0, t_end),
        "min_trunk_height_m": float(d.base_pos[:, 2].min()),
        **zmp_metrics(zmp_err, ticks),
        "foot_pitch": pitch,
        "foot_pitch_max_error_deg": pitch_err,
        "toe_off_max_deg": pitch["toe_off"]["max_deg"],
        "toe_off_planned_max_deg": pitch["toe_off"]["planned_max_deg"],
        "heel_strike_max_deg": pitch["heel_strike"]["max_deg"],
        "heel_strike_planned_max_deg": pitch["heel_strike"]["planned_max_deg"],
        **effort(d, t0, t_end),
        **timing(d, t0, t_end),
        "message_counts": dict(d.counts),
        "thresholds": {
            "fall_tilt_deg": FALL_TILT_DEG,
            "fall_height_m": FALL_HEIGHT_M,
            "contact_force_n": CONTACT_FORCE_N,
            "contact_height_m": CONTACT_HEIGHT_M,
            "polygon_tolerance_m": POLYGON_TOLERANCE_M,
        },
        "plan_params": {k: v for k, v in plan.items() if isinstance(v, (int, float, str, bool)) or v is None},
    }
    metrics["acceptance"] = acceptance(metrics)
    metrics = json_safe(metrics)
    return WalkAnalysis(
        data=d, plan=plan, t0=t0, t0_source=t0_source, t_end=t_end, fall_time=fall_time, tilt=tilt,
        sole_pos=feet.sole_pos, sole_pitch=feet.sole_pitch, contact=feet.contact, corners=feet.corners,
        zmp_tick_t=ticks.t, zmp_margin=ticks.margin, zmp_bounds=ticks.bounds, support_polygons=ticks.polygons,
        plan_t=pfeet.t, plan_sole_pos=pfeet.sole_pos, plan_sole_pitch=pfeet.sole_pitch, plan_contact=pfeet.contact,
        events=events, plan_events=pfeet.events, metrics=metrics,
    )


def compute_metrics(bag_path: str | os.PathLike[str], plan_params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """JSON-serialisable metrics of the walk recorded in ``bag_path`` (see the module docstring).

    ``plan_params``: the planner's parameters (``n_steps``, ``step_length``, ``step_time``,
    ``start_time``, ``end_time``, ...; defaults: thesis table 7.1), optionally
    ``walk_start_time`` [s, sim time] and ``robot_config`` (path).
    """
    return analyse_walk(Path(bag_path), plan_params).metrics
