"""Feet rotation: heel strikes and toe-offs (actual from the recorded feet, planned from FK of the
planned joint trajectory) and the error of each planned event.

Heel strike angle = ``-θ`` at a contact onset (toe up > 0); toe-off angle = ``max θ`` over a
contact interval that ends in a lift-off [deg].  Every planned event is matched to the actual
events of the same foot within ``EVENT_WINDOW_S`` of it (contact chatter after an impact adds
short spurious events; the real one has the largest angle); a planned event with no actual one
counts its whole angle as the error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import SIDES
from heeltoe_walk.metrics.foot_kinematics import FootKinematics, sole_pitch
from heeltoe_walk.metrics.sampling import contact_intervals, interp_rows
from heeltoe_walk.metrics.thresholds import CONTACT_HEIGHT_M, EVENT_WINDOW_S
from heeltoe_walk.metrics.walk_data import WalkData

Events = dict[str, list[dict[str, float]]]  # {"heel_strike": [...], "toe_off": [...]}
EVENT_KINDS = ("heel_strike", "toe_off")


def foot_events(t: np.ndarray, contact: np.ndarray, pitch: np.ndarray) -> dict[str, list[dict[str, float]]]:
    """Heel strikes (contact onsets after a swing: angle = -θ [deg]) and toe-offs (contact
    intervals ending in a lift-off: angle = max θ over the interval [deg]) of one foot."""
    runs = contact_intervals(contact, t)
    heel, toe = [], []
    for a, b in runs:
        if a > 0:  # began during the recording: a touchdown
            heel.append({"t": float(t[a]), "angle_deg": float(-math.degrees(pitch[a]))})
        if b < len(t) - 1:  # ended during the recording: a lift-off
            k = a + int(np.argmax(pitch[a : b + 1]))
            toe.append({"t": float(t[b]), "angle_deg": float(math.degrees(pitch[k])), "t_max": float(t[k])})
    return {"heel_strike": heel, "toe_off": toe}


@dataclass
class PlannedFeet:
    """The planned feet on the sim time axis (plan time + t0), per side."""

    t: np.ndarray
    sole_pos: dict[str, np.ndarray]
    sole_pitch: dict[str, np.ndarray]
    contact: dict[str, np.ndarray]  # lowest sole corner within CONTACT_HEIGHT_M of the ground
    events: dict[str, Events]


def planned_feet(d: WalkData, kin: FootKinematics, t0: float) -> PlannedFeet:
    """FK of the planned joint trajectory on the planned trunk pose (empty without a plan)."""
    out = PlannedFeet(
        t=np.zeros(0),
        sole_pos={s: np.zeros((0, 3)) for s in SIDES},
        sole_pitch={s: np.zeros(0) for s in SIDES},
        contact={s: np.zeros(0, dtype=bool) for s in SIDES},
        events={s: {"heel_strike": [], "toe_off": []} for s in SIDES},
    )
    if d.plan_com_t.size == 0 or d.plan_traj_t.size == 0:
        return out
    tau = d.plan_traj_t
    com = interp_rows(d.plan_com_t, d.plan_com_pos, tau)
    quat = interp_rows(d.plan_com_t, d.plan_com_quat, tau)  # nlerp (normalised in FK)
    psoles = kin.soles(com, quat, d.plan_traj_q)
    out.t = tau + t0
    for s in SIDES:
        out.sole_pos[s] = psoles[s][0]
        out.sole_pitch[s] = sole_pitch(psoles[s][1])
        lowest = kin.corners(*psoles[s])[:, :, 2].min(axis=1)
        out.contact[s] = lowest <= CONTACT_HEIGHT_M
        out.events[s] = foot_events(out.t, out.contact[s], out.sole_pitch[s])
    return out


def pitch_summary(
    events: dict[str, Events], plan_events: dict[str, Events], t0: float, t_end: float
) -> tuple[list[float], dict[str, Any]]:
    """(errors actual - planned of every planned event [deg], per-kind summary) over [t0, t_end]."""

    def in_walk(ev: list[dict[str, float]]) -> list[dict[str, float]]:
        return [e for e in ev if t0 - 1e-9 <= e["t"] <= t_end + 1e-9]

    pitch_errors: list[float] = []
    summary: dict[str, Any] = {}
    for kind in EVENT_KINDS:
        actual_all = [e["angle_deg"] for s in SIDES for e in in_walk(events[s][kind])]
        planned_all = [e["angle_deg"] for s in SIDES for e in plan_events[s][kind] if e["t"] <= t_end + 1e-9]
        errs = []
        for s in SIDES:
            act = in_walk(events[s][kind])
            pln = [e for e in plan_events[s][kind] if e["t"] <= t_end + 1e-9]
            for p in pln:
                near = [a["angle_deg"] for a in act if abs(a["t"] - p["t"]) <= EVENT_WINDOW_S]
                errs.append((max(near) if near else 0.0) - p["angle_deg"])
        pitch_errors += errs
        summary[kind] = {
            "count": len(actual_all),
            "planned_count": len(planned_all),
            "max_deg": max(actual_all) if actual_all else None,
            "mean_deg": float(np.mean(actual_all)) if actual_all else None,
            "planned_max_deg": max(planned_all) if planned_all else None,
            "planned_mean_deg": float(np.mean(planned_all)) if planned_all else None,
            "max_abs_error_deg": float(np.max(np.abs(errs))) if errs else None,
        }
    return pitch_errors, summary
