"""The report figures (time axes: seconds since the walk start t0), one function each, and
:func:`render_figures` (PNG bytes of all of them, one broken plot never loses the report)."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import JOINT_NAMES, SIDES
from heeltoe_walk.metrics import WalkAnalysis, contact_intervals
from heeltoe_walk.report.formatting import fmt
from heeltoe_walk.report.plotting import SIDE_COLOR, SIDE_NAME, add_footprints, figure, png, subplots, time_axis, top_view

_log = logging.getLogger(__name__)


def fig_xy(a: WalkAnalysis) -> Any:
    """XY: footprints (planned outlines, actual at mid-contact), support polygons, ZMP, trunk."""
    d = a.data
    fig, (ax,) = subplots(12, 4.2, 1, 1)
    for k, fp in enumerate(d.plan_footprints):
        p = np.vstack([fp, fp[:1]])
        ax.plot(p[:, 0], p[:, 1], color="#e0a020", lw=1.2, label="planned footprint" if k == 0 else None)
    add_footprints(ax, a, 0.25, "actual {side} foot (mid-contact)")
    step = max(1, len(a.support_polygons) // 60)
    first = True
    for hull in a.support_polygons[::step]:
        if len(hull) >= 3:
            p = np.vstack([hull, hull[:1]])
            ax.plot(p[:, 0], p[:, 1], color="0.45", lw=0.5, alpha=0.6, label="actual support polygon" if first else None)
            first = False
    if d.plan_zmp.size:
        ax.plot(d.plan_zmp[:, 0], d.plan_zmp[:, 1], "k--", lw=1.0, label="planned ZMP")
    if d.zmp_ref.size:
        ax.plot(d.zmp_ref[:, 0], d.zmp_ref[:, 1], color="purple", lw=0.8, alpha=0.8, label="controller ZMP reference")
    if d.zmp_meas.size:
        w = (d.zmp_meas_t >= a.t0) & (d.zmp_meas_t <= a.t_end)
        ax.plot(d.zmp_meas[w, 0], d.zmp_meas[w, 1], color="green", lw=0.8, alpha=0.8, label="measured ZMP")
    if d.plan_com_pos.size:
        ax.plot(d.plan_com_pos[:, 0], d.plan_com_pos[:, 1], color="0.2", lw=0.8, ls="-.", label="planned trunk")
    ax.plot(d.base_pos[:, 0], d.base_pos[:, 1], color="teal", lw=1.0, label="actual trunk")
    top_view(ax, "Footprints, support polygons and ZMP (odom, top view)", -0.14, 5)
    return fig


def fig_zmp_time(a: WalkAnalysis) -> Any:
    """ZMP x and y vs time: measured, controller reference, plan; band = actual support polygon extent."""
    d = a.data
    fig, axes = subplots(12, 5.5, 2, 1)
    tt = a.zmp_tick_t - a.t0
    for i, (ax, name) in enumerate(zip(axes, ("x", "y"))):
        if len(tt):
            lo, hi = a.zmp_bounds[:, 2 * i], a.zmp_bounds[:, 2 * i + 1]
            ax.fill_between(tt, lo, hi, color="0.8", alpha=0.7, step="mid", label="actual support polygon extent")
        if d.plan_zmp.size:
            ax.plot(d.plan_zmp_t, d.plan_zmp[:, i], "k--", lw=0.9, label="planned ZMP")
        if d.zmp_ref.size:
            ax.plot(d.zmp_ref_t - a.t0, d.zmp_ref[:, i], color="purple", lw=1.0, label="controller reference")
        if d.zmp_meas.size:
            ax.plot(d.zmp_meas_t - a.t0, d.zmp_meas[:, i], color="green", lw=0.8, label="measured")
        time_axis(ax, a, f"ZMP {name} [m]", clip=True)
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=7, ncol=5)
    axes[-1].set_xlabel("time since walk start [s]")
    axes[0].set_title("ZMP against time", loc="right")
    return fig


def fig_trunk(a: WalkAnalysis) -> Any:
    """Trunk (base_link) position: planned com_reference vs odom ground truth."""
    d = a.data
    fig, axes = subplots(12, 6, 3, 1)
    for i, (ax, name) in enumerate(zip(axes, "xyz")):
        if d.plan_com_pos.size:
            ax.plot(d.plan_com_t, d.plan_com_pos[:, i], "k--", lw=1.0, label="reference")
        ax.plot(d.odom_t - a.t0, d.base_pos[:, i], color="teal", lw=1.0, label="actual")
        time_axis(ax, a, f"trunk {name} [m]")
        if i == 0:
            ax.legend(loc="upper left", fontsize=7)
            ax.set_title("Trunk position: reference vs actual")
    ax.set_xlabel("time since walk start [s]")
    return fig


def fig_joints(a: WalkAnalysis) -> Any:
    """The 12 joint angles: measured, commanded (/joint_commands), planned."""
    d = a.data
    fig, axes = subplots(14, 6, 2, 6)
    for k, (ax, name) in enumerate(zip(axes, JOINT_NAMES)):
        if d.plan_traj_q.size:
            ax.plot(d.plan_traj_t, np.degrees(d.plan_traj_q[:, k]), "k--", lw=0.8, label="planned")
        if d.q_cmd.size:
            ax.plot(d.cmd_t - a.t0, np.degrees(d.q_cmd[:, k]), color="orange", lw=0.9, label="commanded")
        ax.plot(d.js_t - a.t0, np.degrees(d.q[:, k]), color=SIDE_COLOR[name[:2]], lw=0.8, label="measured")
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3)
        if k == 0:
            ax.legend(fontsize=6, loc="best")
        if k % 6 == 0:
            ax.set_ylabel("angle [deg]", fontsize=8)
        if k >= 6:
            ax.set_xlabel("t [s]", fontsize=8)
    fig.suptitle("Joint angles (measured vs commanded vs planned)")
    return fig


def fig_foot_pitch(a: WalkAnalysis) -> Any:
    """Sole pitch per foot, planned vs actual, heel strikes (▼) and toe-offs (▲); shaded = in contact."""
    d = a.data
    fig, axes = subplots(12, 5.5, 2, 1)
    for ax, s in zip(axes, SIDES):
        t = d.js_t - a.t0
        for i0, i1 in contact_intervals(a.contact[s], d.js_t):
            ax.axvspan(t[i0], t[i1], color=SIDE_COLOR[s], alpha=0.08, lw=0)
        if a.plan_t.size:
            ax.plot(a.plan_t - a.t0, np.degrees(a.plan_sole_pitch[s]), "k--", lw=0.9, label="planned")
        ax.plot(t, np.degrees(a.sole_pitch[s]), color=SIDE_COLOR[s], lw=1.0, label="actual")
        for kind, marker, sign in (("heel_strike", "v", -1.0), ("toe_off", "^", 1.0)):
            ev = a.events[s][kind]
            if ev:
                tk = [e.get("t_max", e["t"]) - a.t0 for e in ev]
                ax.plot(tk, [sign * e["angle_deg"] for e in ev], marker, color=SIDE_COLOR[s], ms=6,
                        label=f"actual {kind.replace('_', ' ')}")
            pev = a.plan_events[s][kind]
            if pev:
                tk = [e.get("t_max", e["t"]) - a.t0 for e in pev]
                ax.plot(tk, [sign * e["angle_deg"] for e in pev], marker, mfc="none", color="k", ms=7,
                        label=f"planned {kind.replace('_', ' ')}")
        time_axis(ax, a, f"{SIDE_NAME[s]} sole pitch [deg]\n(+ heel up, − toe up)",
                  legend={"loc": "upper left", "bbox_to_anchor": (1.0, 1.0), "fontsize": 7, "ncol": 1}, clip=True)
    ax.set_xlabel("time since walk start [s]")
    fig.suptitle("Feet rotation: heel strike and toe-off")
    return fig


def fig_timing(a: WalkAnalysis) -> Any:
    """Control loop timing: controller-reported tick statistics, wall period of /joint_commands, sim vs wall time."""
    d = a.data
    fig, (ax1, ax2, ax3) = subplots(12, 3.6, 1, 3)
    series: dict[str, list[tuple[float, float]]] = {}
    for entry in d.diagnostics:
        if "heeltoe_controller" not in entry["name"]:
            continue
        for key, value in entry["values"].items():
            try:
                v = float(value)
            except ValueError:
                continue
            if any(x in key for x in ("p50", "p90", "p95", "p99", "max", "jitter", "period")) and "tick" in key:
                series.setdefault(key, []).append((entry["t"] - a.t0, v))
    for key, pts in sorted(series.items()):
        arr = np.array(pts)
        ax1.plot(arr[:, 0], arr[:, 1], ".-", lw=0.8, label=key)
    if series:
        ax1.legend(fontsize=7)
    else:
        ax1.text(0.5, 0.5, "controller reports no\ntick statistics in /diagnostics", ha="center", va="center",
                 transform=ax1.transAxes, fontsize=9, color="0.4")
    ax1.set_title("controller tick statistics", fontsize=9)
    ax1.set_xlabel("time since walk start [s]")
    ax1.grid(True, lw=0.3)
    if d.cmd_wall.size > 2:
        periods = np.diff(d.cmd_wall) * 1e3
        periods = periods[np.isfinite(periods) & (periods >= 0)]
        if periods.size:
            hi = float(np.percentile(periods, 99.5)) * 1.2 + 1e-3
            ax2.hist(np.clip(periods, 0, hi), bins=60, color="orange")
            ax2.axvline(np.percentile(periods, 50), color="k", lw=0.8, label=f"p50 {np.percentile(periods, 50):.2f} ms")
            ax2.axvline(np.percentile(periods, 99), color="crimson", lw=0.8, label=f"p99 {np.percentile(periods, 99):.2f} ms")
            ax2.legend(fontsize=7)
    ax2.ticklabel_format(axis="x", useOffset=False)
    ax2.set_title("wall-clock period of /joint_commands", fontsize=9)
    ax2.set_xlabel("period [ms]")
    ax2.grid(True, lw=0.3)
    if d.clock_sim.size > 1:
        ax3.plot(d.clock_wall - d.clock_wall[0], d.clock_sim - d.clock_sim[0], color="teal", lw=1.0, label="/clock")
        lim = float(d.clock_wall[-1] - d.clock_wall[0])
        ax3.plot([0, lim], [0, lim], "k:", lw=0.8, label="real time")
        rtf = a.metrics.get("real_time_factor")
        ax3.set_title(f"sim time vs wall time (RTF {fmt(rtf, '.2f')})", fontsize=9)
        ax3.legend(fontsize=7)
    else:
        ax3.set_title("sim time vs wall time (no /clock)", fontsize=9)
    ax3.set_xlabel("wall time [s]")
    ax3.set_ylabel("sim time [s]")
    ax3.grid(True, lw=0.3)
    return fig


FIGURES: tuple[tuple[str, str, Callable[[WalkAnalysis], Any]], ...] = (
    ("xy", "Top view: footprints, support polygons, ZMP", fig_xy),
    ("zmp", "ZMP x and y against time", fig_zmp_time),
    ("trunk", "Trunk reference vs actual", fig_trunk),
    ("joints", "Joint angles", fig_joints),
    ("pitch", "Feet rotation (heel strike, toe-off)", fig_foot_pitch),
    ("timing", "Control loop timing", fig_timing),
)


def render_figures(a: WalkAnalysis, out_dir: str | os.PathLike[str] | None = None) -> dict[str, bytes]:
    """PNG bytes of every report figure (also written to ``out_dir/<name>.png`` when given)."""
    pngs: dict[str, bytes] = {}
    for name, _title, make in FIGURES:
        try:
            pngs[name] = png(make(a))
        except Exception as err:  # noqa: BLE001 - one broken plot must not lose the report
            _log.error("figure %s failed: %r", name, err)
            fig = figure(6, 1.5)
            fig.text(0.5, 0.5, f"figure '{name}' failed: {err!r}", ha="center", va="center", fontsize=8)
            pngs[name] = png(fig)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for name, data in pngs.items():
            (out / f"{name}.png").write_bytes(data)
    return pngs
