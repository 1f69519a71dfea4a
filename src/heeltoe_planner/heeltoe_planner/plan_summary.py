"""The figures every plan summary shares (``Plan.summary``: straight, turning and continued plans).

Each helper returns a few consecutive keys, so the summaries keep their key order:

* ``duration_s`` (last sample time [s]), ``samples``, ``sample_time_s``, ``heel_toe``, ``ik_method``;
* ``min_zmp_margin_m`` (the smallest signed distance of the ZMP inside the support polygon [m],
  :func:`heeltoe_planner.support_polygon.signed_distances`) and the time it occurs;
* ``three_mass_zmp_error_max_m`` (max |ZMP of the three-mass model - planned ZMP| [m]) and
  ``rest_correction_max_m`` (max |trunk correction| [m]);
* ``min_sole_height_m`` (lowest point of any sole [m]) and ``max_contact_edge_height_m`` (max
  |height| of the edges in contact [m]).

:func:`plan_values` formats a published plan's figures for the planner node's ``/diagnostics``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import WalkParams
from heeltoe_msgs_py.diagnostics import DURATION_S
from heeltoe_planner.swing import contact_edge_height, lowest_sole_height


def summary_head(params: WalkParams, t: np.ndarray, n: int) -> dict[str, Any]:
    """The keys a plan summary starts with: duration, sample count and time, heel-toe, IK method."""
    return {
        "duration_s": float(t[-1]),
        "samples": int(n),
        "sample_time_s": params.sample_time,
        "heel_toe": params.heel_toe,
        "ik_method": params.ik_method,
    }


def margin_summary(t: np.ndarray, margin: np.ndarray) -> dict[str, Any]:
    """The smallest ZMP margin [m] over samples at ``t`` and when it occurs [s]."""
    return {
        "min_zmp_margin_m": float(np.min(margin)),
        "min_zmp_margin_t_s": float(t[int(np.argmin(margin))]),
    }


def zmp_error_summary(zmp3: np.ndarray, zmp: np.ndarray, correction: np.ndarray) -> dict[str, Any]:
    """Max three-mass ZMP error against the planned ZMP [m] and max trunk rest correction [m]."""
    return {
        "three_mass_zmp_error_max_m": float(np.max(np.abs(zmp3 - zmp))),
        "rest_correction_max_m": float(np.max(np.abs(correction))),
    }


def sole_summary(robot: RobotParams, feet: Mapping[str, Any]) -> dict[str, Any]:
    """Lowest sole point [m] and max |height| of the contact edges [m] over both feet."""
    return {
        "min_sole_height_m": min(float(np.min(lowest_sole_height(robot, f))) for f in feet.values()),
        "max_contact_edge_height_m": max(float(np.nanmax(np.abs(contact_edge_height(robot, f)))) for f in feet.values()),
    }


def plan_values(plan: Any) -> dict[str, object]:
    """The planner's /diagnostics values of a published plan (a :class:`~heeltoe_planner.plan.Plan`):
    its summary's figures, formatted, in the contract's units."""
    s = plan.summary
    values: dict[str, object] = {
        "heel_toe": plan.params.heel_toe,
        "trunk_model": s.get("trunk_model", ""),
        DURATION_S: f"{s['duration_s']:.3f}",
        "samples": s["samples"],
        "min_zmp_margin_mm": f"{1e3 * s['min_zmp_margin_m']:.2f}",
        "three_mass_zmp_error_max_mm": f"{1e3 * s['three_mass_zmp_error_max_m']:.3g}",
        "max_transition_residual_m": f"{s['max_transition_residual_m']:.2e}",
        "planning_time_ms": f"{s['planning_time_ms']:.1f}",
    }
    if "whole_body_zmp_error_rms_m" in s:
        values["whole_body_zmp_error_rms_mm"] = f"{1e3 * s['whole_body_zmp_error_rms_m']:.1f}"
        values["whole_body_zmp_error_max_mm"] = f"{1e3 * s['whole_body_zmp_error_max_m']:.1f}"
    if plan.transition is not None:
        values["theta_i_rad"] = f"{plan.transition.theta_i:.4f}"
        values["theta_e_rad"] = f"{plan.transition.theta_e:.4f}"
    return values

