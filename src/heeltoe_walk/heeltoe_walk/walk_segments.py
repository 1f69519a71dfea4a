"""The walks of one recording, each against its own plan (issue #14 acceptance), ROS-free.

An online session records several plans: updates spliced into a walk (their samples before the
splice are the running plan's, :mod:`heeltoe_planner.continuation`, so the newest update of a
walk holds the whole walk as run), and new walks from rest after a stop (a stop-and-go, a goal
after a finished walk).  :func:`heeltoe_walk.metrics.analyse_walk` compares a recording with
*one* plan -- the last one published -- from the first walk's start, so a second walk from rest
made every toe-off and heel strike of the first count against a plan that had none (a stop and
go: "pitch error 34°").

:func:`walk_segments` finds the walks in the controller's ``/diagnostics`` (a segment per
``walk_start_s``, with the highest ``plan_seq`` the controller ran in it) and picks that plan's
four messages (the joint trajectory by its ``frame_id`` sequence number,
:mod:`heeltoe_msgs_py.plan_id`; the paths and markers by the header stamp the planner gives all
four).  :func:`segment_metrics` runs the metrics once per segment, with only that plan, from its
walk start; :func:`summarise_segments` gives the worst figures over all walks (the acceptance:
ZMP inside the support polygon, ZMP RMS per axis, toe-off / heel-strike pitch against plan).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from heeltoe_msgs_py import diagnostics as dg
from heeltoe_msgs_py.contract import (
    NODE_CONTROLLER,
    TOPIC_DIAGNOSTICS,
    TOPIC_PLAN_COM,
    TOPIC_PLAN_FOOTSTEPS,
    TOPIC_PLAN_JOINT_TRAJECTORY,
    TOPIC_PLAN_ZMP,
)
from heeltoe_msgs_py.plan_id import parse_plan_id

PLAN_TOPICS = (TOPIC_PLAN_JOINT_TRAJECTORY.name, TOPIC_PLAN_ZMP.name, TOPIC_PLAN_COM.name, TOPIC_PLAN_FOOTSTEPS.name)
Decoded = Mapping[str, Sequence[tuple[int, Any]]]


@dataclass(frozen=True)
class Segment:
    """One walk of a recording: its start [s, sim time], the plan it ended with (sequence number)
    and that plan's four messages ``{topic: [(log_ns, msg)]}`` (empty where not recorded)."""

    walk_start: float
    plan_seq: int
    plan: dict[str, list[tuple[int, Any]]]


def _stamp_ns(msg: Any) -> int | None:
    header = getattr(msg, "header", None)
    if header is None:
        markers = getattr(msg, "markers", None)
        header = getattr(markers[0], "header", None) if markers else None
    if header is None:
        return None
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def controller_walks(decoded: Decoded) -> list[tuple[float, int]]:
    """(walk start [s], highest plan sequence number run) per walk, in order, from the
    controller's ``/diagnostics`` (``walk_start_s``, ``plan_seq``)."""
    walks: dict[float, int] = {}
    for _, arr in decoded.get(TOPIC_DIAGNOSTICS.name, []):
        for st in arr.status:
            if not str(st.name).endswith(NODE_CONTROLLER):
                continue
            v = {str(kv.key): str(kv.value) for kv in st.values}
            ws, seq = v.get("walk_start_s", "n/a"), v.get("plan_seq", "n/a")
            if ws == "n/a" or seq == "n/a" or v.get(dg.STATE) not in ("WALKING", "DONE"):
                continue
            try:
                t, k = float(ws), int(seq)
            except ValueError:
                continue
            if math.isfinite(t):
                walks[t] = max(k, walks.get(t, k))
    return sorted(walks.items())


def walk_segments(decoded: Decoded) -> list[Segment]:
    """The walks of ``decoded`` with their plans (module docstring); a walk whose plan was not
    recorded is left out."""
    trajs = decoded.get(TOPIC_PLAN_JOINT_TRAJECTORY.name, [])
    by_seq: dict[int, tuple[int, Any]] = {}
    for log_ns, m in trajs:
        try:
            pid = parse_plan_id(str(m.header.frame_id))
        except Exception:  # noqa: BLE001 - a foreign plan message: not one of ours
            continue
        if pid.seq is not None:
            by_seq[pid.seq] = (log_ns, m)
    out: list[Segment] = []
    for t0, seq in controller_walks(decoded):
        if seq not in by_seq:
            continue
        log_ns, traj = by_seq[seq]
        stamp = _stamp_ns(traj)
        plan: dict[str, list[tuple[int, Any]]] = {TOPIC_PLAN_JOINT_TRAJECTORY.name: [(log_ns, traj)]}
        for topic in PLAN_TOPICS[1:]:
            same = [(n, m) for n, m in decoded.get(topic, []) if stamp is not None and _stamp_ns(m) == stamp]
            plan[topic] = same[-1:]
        out.append(Segment(t0, seq, plan))
    return out


def segment_metrics(source: str | os.PathLike[str] | Decoded,
                    plan_params: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """The metrics of every walk of the recording against its own plan: a list of
    ``{"walk_start_s", "plan_seq", "metrics"}`` (metrics of :func:`heeltoe_walk.metrics.analyse_walk`
    over that walk's plan from its start)."""
    from heeltoe_walk.metrics import analyse_walk, last_episode, read_walk_bag

    decoded = read_walk_bag(source) if isinstance(source, (str, os.PathLike)) else source
    decoded = last_episode(decoded)
    out = []
    for seg in walk_segments(decoded):
        one = {k: v for k, v in decoded.items() if k not in PLAN_TOPICS}
        one.update(seg.plan)
        params = dict(plan_params or {})
        params["walk_start_time"] = seg.walk_start
        a = analyse_walk(one, params)
        out.append({"walk_start_s": seg.walk_start, "plan_seq": seg.plan_seq, "metrics": a.metrics})
    return out


def summarise_segments(segments: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Worst figures over the walks: ``walks``, ``zmp_rms_x_mm`` / ``zmp_rms_y_mm`` (max),
    ``zmp_inside_fraction`` (min), ``foot_pitch_max_error_deg`` (max over toe-offs and heel
    strikes against each walk's plan), ``fell`` (any)."""

    def worst(key: str, fn: Any) -> float | None:
        vals = [float(s["metrics"][key]) for s in segments if s["metrics"].get(key) is not None]
        return fn(vals) if vals else None

    return {
        "walks": len(segments),
        "plan_seqs": [int(s["plan_seq"]) for s in segments],
        "zmp_rms_x_mm": worst("zmp_rms_x_mm", max),
        "zmp_rms_y_mm": worst("zmp_rms_y_mm", max),
        "zmp_inside_fraction": worst("zmp_inside_fraction", min),
        "foot_pitch_max_error_deg": worst("foot_pitch_max_error_deg", max),
        "fell": any(bool(s["metrics"].get("fell")) for s in segments),
    }


__all__ = ["Segment", "controller_walks", "segment_metrics", "summarise_segments", "walk_segments"]
