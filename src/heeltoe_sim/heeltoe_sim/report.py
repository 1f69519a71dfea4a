"""The walk report: one self-contained ``report.html`` (plots as base64 PNG, the GIF inline).

Sections: run summary; acceptance criteria (pass/fail); all metrics; the comparison with the
``zmp_feedback:=false`` and flat-foot (``heel_toe:=false``) runs when given; the replay GIF;
figures -- XY view (planned and actual footprints, actual support polygons, planned /
controller-reference / measured ZMP, trunk path), ZMP x and y against time with the bounds of
the actual support polygon, trunk reference vs actual (x, y, z), the 12 joint angles (measured,
commanded, planned), sole pitch with heel strikes and toe-offs (planned vs actual), and control
loop timing.  Definitions of every number: :mod:`heeltoe_sim.metrics`.

Matplotlib is used through ``Figure`` + the Agg canvas only (no pyplot, no global backend).
"""

from __future__ import annotations

import base64
import html
import io
import json
import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from heeltoe_msgs_py.contract import JOINT_NAMES, SIDES
from heeltoe_sim.metrics import ACCEPTANCE, WalkAnalysis, analyse_walk, iter_metric_rows

_log = logging.getLogger(__name__)

SIDE_COLOR = {"l_": "#d0502e", "r_": "#3a6fd8"}
SIDE_NAME = {"l_": "left", "r_": "right"}

# walk.py's variant names -> the parameter change they stand for
VARIANT_LABELS = {
    "heel_toe": "heel-toe (this walk)",
    "no_zmp_feedback": "zmp_feedback:=false",
    "zmp_feedback_on": "zmp_feedback:=true",
    "flat_foot": "heel_toe:=false (flat foot)",
    "thesis_pure": "thesis-pure (config/thesis.yaml)",
}

# comparison rows: (label, metrics key, unit, format)
COMPARISON_ROWS: tuple[tuple[str, str, str, str], ...] = (
    ("completed without a fall", "completed", "", ""),
    ("steps completed", "steps_completed", "", "d"),
    ("fall time (into the walk)", "fall_time_s", "s", ".2f"),
    ("ZMP RMS x", "zmp_rms_x_mm", "mm", ".1f"),
    ("ZMP RMS y", "zmp_rms_y_mm", "mm", ".1f"),
    ("ZMP inside support polygon", "zmp_inside_fraction", "%", "pct"),
    ("energy Σ|τ q̇|Δt", "energy_j", "J", ".1f"),
    ("peak knee torque", "peak_knee_torque_nm", "N m", ".1f"),
    ("knee angle range", "knee_angle_range_deg", "deg", ".1f"),
    ("walking speed", "walking_speed_mps", "m/s", ".3f"),
    ("final position error", "final_position_error_m", "m", ".3f"),
    ("toe-off pitch (max)", "toe_off_max_deg", "deg", ".1f"),
    ("heel-strike pitch (max)", "heel_strike_max_deg", "deg", ".1f"),
)


# ---------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------
def _fmt(value: Any, spec: str = ".4g") -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if spec == "pct" and isinstance(value, (int, float)):
        return f"{100.0 * value:.1f}"
    if isinstance(value, (int, float)) and spec:
        try:
            return format(value, spec)
        except (TypeError, ValueError):
            return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def _vlines(ax: Any, a: WalkAnalysis) -> None:
    ax.axvline(0.0, color="0.6", lw=0.8, ls=":")
    if a.fall_time is not None:
        ax.axvline(a.fall_time - a.t0, color="crimson", lw=1.2, ls="--", label="fall")


# ---------------------------------------------------------------------------------------
# figures (time axes: seconds since the walk start t0)
# ---------------------------------------------------------------------------------------
def fig_xy(a: WalkAnalysis) -> Any:
    """XY: footprints (planned outlines, actual at mid-contact), support polygons, ZMP, trunk."""
    d = a.data
    fig = _figure(12, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    for k, fp in enumerate(d.plan_footprints):
        p = np.vstack([fp, fp[:1]])
        ax.plot(p[:, 0], p[:, 1], color="#e0a020", lw=1.2, label="planned footprint" if k == 0 else None)
    from matplotlib.patches import Polygon

    for s in SIDES:
        first = True
        runs = _contact_runs(a.contact[s], d.js_t)
        for i0, i1 in runs:
            k = (i0 + i1) // 2
            c = a.corners[s][k][:, :2]
            ax.add_patch(Polygon(c, closed=True, fc=SIDE_COLOR[s], ec=SIDE_COLOR[s], alpha=0.25,
                                 label=f"actual {SIDE_NAME[s]} foot (mid-contact)" if first else None))
            first = False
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
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m] (left +)")
    ax.set_title("Footprints, support polygons and ZMP (odom, top view)")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7, ncol=5)
    return fig


def online_entry(summary: Mapping[str, Any]) -> Mapping[str, Any] | None:
    """The ``online`` entry of walk.py's summary (its main walk), or None for a fixed walk."""
    walks = summary.get("walks") if isinstance(summary, Mapping) else None
    main = walks.get("heel_toe") if isinstance(walks, Mapping) else None
    online = main.get("online") if isinstance(main, Mapping) else summary.get("online")
    return online if isinstance(online, Mapping) and online else None


def commanded_paths(online: Mapping[str, Any], t_end: float) -> dict[str, np.ndarray]:
    """The commanded paths of an online walk: ``goals`` (rows x, y, ψ: the start, then each goal
    pose in the order given) and ``cmd_vel`` (rows t, x, y, ψ: the /cmd_vel schedule integrated
    from the origin, :func:`heeltoe_sim.path_tracking.integrate_cmd_vel`); only those it has."""
    from heeltoe_sim.path_tracking import goal_path, integrate_cmd_vel

    out: dict[str, np.ndarray] = {}
    goals = ([list(online["goal"])] if online.get("goal") else []) + [list(g[2:5]) for g in online.get("goal_at") or []]
    if goals:
        out["goals"] = goal_path((0.0, 0.0, 0.0), goals)
    if online.get("cmd_vel"):
        out["cmd_vel"] = integrate_cmd_vel(online["cmd_vel"], t_end=max(t_end, 0.0))
    return out


def fig_online_path(a: WalkAnalysis, online: Mapping[str, Any]) -> Any:
    """Top view of an online walk: the actual footprints (at mid-contact, rotated by their yaw),
    the commanded path (goal poses / integrated /cmd_vel) and the walked trunk path (odom)."""
    from matplotlib.patches import Polygon

    d = a.data
    fig = _figure(8, 6.5)
    ax = fig.add_subplot(1, 1, 1)
    for s in SIDES:
        first = True
        for i0, i1 in _contact_runs(a.contact[s], d.js_t):
            c = a.corners[s][(i0 + i1) // 2][:, :2]
            ax.add_patch(Polygon(c, closed=True, fc=SIDE_COLOR[s], ec=SIDE_COLOR[s], alpha=0.3,
                                 label=f"{SIDE_NAME[s]} footprint (actual, mid-contact)" if first else None))
            first = False
    t_end = float(d.odom_t[-1]) if d.odom_t.size else 0.0
    paths = commanded_paths(online, t_end)
    if "cmd_vel" in paths:
        p = paths["cmd_vel"]
        ax.plot(p[:, 1], p[:, 2], color="k", ls="--", lw=1.2, label="commanded: /cmd_vel integrated")
    if "goals" in paths:
        g = paths["goals"]
        ax.plot(g[:, 0], g[:, 1], color="k", ls=":", lw=1.2, marker="o", ms=4, label="commanded: goal poses")
        ax.quiver(g[1:, 0], g[1:, 1], np.cos(g[1:, 2]), np.sin(g[1:, 2]), color="k", scale=12, width=0.004)
    if d.base_pos.size:
        ax.plot(d.base_pos[:, 0], d.base_pos[:, 1], color="teal", lw=1.4, label="walked: trunk (odom)")
        fin = online.get("final_pose")
        if fin:
            ax.quiver([fin[0]], [fin[1]], [math.cos(fin[2])], [math.sin(fin[2])], color="teal", scale=12, width=0.005)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m] (left +)")
    ax.set_title("Online walk: commanded and walked path, footprints (odom, top view)")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=7, ncol=2)
    return fig


def _path_tracking_html(online: Mapping[str, Any]) -> str:
    pt = online.get("path_tracking") or {}
    if not pt:
        return '<p class="na">no path-tracking figures in the summary</p>'
    return _table([(html.escape(str(k)), html.escape(_fmt(v) if not isinstance(v, (list, tuple))
                                                    else ", ".join(_fmt(x) for x in v))) for k, v in pt.items()],
                  header=("figure", "value"), raw=True)


def _contact_runs(flag: np.ndarray, t: np.ndarray) -> list[tuple[int, int]]:
    from heeltoe_sim.metrics import _intervals

    return _intervals(flag, t)


def fig_zmp_time(a: WalkAnalysis) -> Any:
    """ZMP x and y vs time: measured, controller reference, plan; band = actual support polygon extent."""
    d = a.data
    fig = _figure(12, 5.5)
    axes = [fig.add_subplot(2, 1, i + 1) for i in range(2)]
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
        _vlines(ax, a)
        ax.set_ylabel(f"ZMP {name} [m]")
        ax.grid(True, lw=0.3)
        ax.set_xlim(-0.5, a.t_end - a.t0 + 0.5)
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=7, ncol=5)
    axes[-1].set_xlabel("time since walk start [s]")
    axes[0].set_title("ZMP against time", loc="right")
    return fig


def fig_trunk(a: WalkAnalysis) -> Any:
    """Trunk (base_link) position: planned com_reference vs odom ground truth."""
    d = a.data
    fig = _figure(12, 6)
    for i, name in enumerate("xyz"):
        ax = fig.add_subplot(3, 1, i + 1)
        if d.plan_com_pos.size:
            ax.plot(d.plan_com_t, d.plan_com_pos[:, i], "k--", lw=1.0, label="reference")
        ax.plot(d.odom_t - a.t0, d.base_pos[:, i], color="teal", lw=1.0, label="actual")
        _vlines(ax, a)
        ax.set_ylabel(f"trunk {name} [m]")
        ax.grid(True, lw=0.3)
        if i == 0:
            ax.legend(loc="upper left", fontsize=7)
            ax.set_title("Trunk position: reference vs actual")
    ax.set_xlabel("time since walk start [s]")
    return fig


def fig_joints(a: WalkAnalysis) -> Any:
    """The 12 joint angles: measured, commanded (/joint_commands), planned."""
    d = a.data
    fig = _figure(14, 6)
    for k, name in enumerate(JOINT_NAMES):
        ax = fig.add_subplot(2, 6, k + 1)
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
    fig = _figure(12, 5.5)
    for i, s in enumerate(SIDES):
        ax = fig.add_subplot(2, 1, i + 1)
        t = d.js_t - a.t0
        for i0, i1 in _contact_runs(a.contact[s], d.js_t):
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
        _vlines(ax, a)
        ax.set_ylabel(f"{SIDE_NAME[s]} sole pitch [deg]\n(+ heel up, − toe up)")
        ax.grid(True, lw=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, ncol=1)
        ax.set_xlim(-0.5, a.t_end - a.t0 + 0.5)
    ax.set_xlabel("time since walk start [s]")
    fig.suptitle("Feet rotation: heel strike and toe-off")
    return fig


def fig_timing(a: WalkAnalysis) -> Any:
    """Control loop timing: controller-reported tick statistics, wall period of /joint_commands, sim vs wall time."""
    d = a.data
    fig = _figure(12, 3.6)
    ax1, ax2, ax3 = (fig.add_subplot(1, 3, i + 1) for i in range(3))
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
        ax3.set_title(f"sim time vs wall time (RTF {_fmt(rtf, '.2f')})", fontsize=9)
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
            pngs[name] = _png(make(a))
        except Exception as err:  # noqa: BLE001 - one broken plot must not lose the report
            _log.error("figure %s failed: %r", name, err)
            fig = _figure(6, 1.5)
            fig.text(0.5, 0.5, f"figure '{name}' failed: {err!r}", ha="center", va="center", fontsize=8)
            pngs[name] = _png(fig)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for name, data in pngs.items():
            (out / f"{name}.png").write_bytes(data)
    return pngs


# ---------------------------------------------------------------------------------------
# HTML
# ---------------------------------------------------------------------------------------
_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:24px;color:#222;max-width:1400px}
h1{font-size:22px}h2{font-size:18px;margin-top:28px;border-bottom:1px solid #ddd;padding-bottom:4px}
table{border-collapse:collapse;font-size:13px;margin:8px 0}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#f3f3f3}td.num{text-align:right;font-variant-numeric:tabular-nums}
.pass{background:#d9f2d9;font-weight:600}.fail{background:#f7d4d4;font-weight:600}.na{background:#eee;color:#666}
img.fig{max-width:100%;border:1px solid #eee;margin:6px 0}
.small{font-size:12px;color:#555}
code{background:#f5f5f5;padding:0 3px}
"""


def _table(rows: Sequence[Sequence[str]], header: Sequence[str] | None = None, raw: bool = False) -> str:
    out = ["<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>")
    for row in rows:
        cells = []
        for i, c in enumerate(row):
            cls = ' class="num"' if i > 0 and _looks_numeric(c) else ""
            cells.append(f"<td{cls}>{c if raw else html.escape(c)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _looks_numeric(text: str) -> bool:
    try:
        float(text.split(" ")[0])
        return True
    except ValueError:
        return False


def _acceptance_html(metrics: Mapping[str, Any]) -> str:
    acc = metrics.get("acceptance", {})
    rows = []
    for name in ACCEPTANCE:
        e = acc.get(name)
        if e is None:
            continue
        ok = e.get("pass")
        cls, word = {True: ("pass", "PASS"), False: ("fail", "FAIL"), None: ("na", "n/a")}[ok]
        value = e.get("value")
        if name == "zmp_inside_support_98pct" and isinstance(value, (int, float)):
            shown = f"{100 * value:.2f} %"
        elif name == "zmp_rms_20mm" and isinstance(value, list):
            shown = f"x {_fmt(value[0], '.1f')} mm, y {_fmt(value[1], '.1f')} mm"
        elif name == "final_position_within_5cm":
            shown = f"{_fmt(value, '.3f')} m"
        elif name == "foot_pitch_within_2deg":
            shown = f"{_fmt(value, '.2f')} deg"
        else:
            shown = _fmt(value)
        rows.append(
            [html.escape(e.get("description", name)), html.escape(shown), f'<span class="{cls}">&nbsp;{word}&nbsp;</span>']
        )
    return _table(rows, ["criterion", "value", "result"], raw=True)


def _comparison_html(metrics: Mapping[str, Any], comparisons: Mapping[str, Mapping[str, Any]]) -> str:
    columns: list[tuple[str, Mapping[str, Any]]] = [("this walk", metrics)] + [
        (VARIANT_LABELS.get(k, k), v) for k, v in comparisons.items()
    ]
    header = ["quantity", "unit"] + [name for name, _ in columns]
    rows = []
    for label, key, unit, spec in COMPARISON_ROWS:
        base = metrics.get(key)
        row = [label, unit]
        for i, (_name, m) in enumerate(columns):
            v = m.get(key)
            text = _fmt(v, spec) if "error" not in m or key in m else "analysis failed"
            if i > 0 and isinstance(v, (int, float)) and not isinstance(v, bool) and isinstance(base, (int, float)) \
                    and not isinstance(base, bool) and base not in (0, 0.0) and spec not in ("d", "pct"):
                text += f" (×{v / base:.2f})"
            row.append(text)
        rows.append(row)
    return _table(rows, header) + (
        '<p class="small">Ratios in parentheses are relative to this walk. Variants: '
        "<code>zmp_feedback:=false/true</code> (preview control without / with the measured-ZMP "
        "feedback: whichever this walk did not use), <code>heel_toe:=false</code> (flat-foot baseline), "
        "thesis-pure (<code>walk.py --profile thesis</code>: the thesis' model end to end, every aid beyond "
        "it off; docs/results.md says where and why it falls, if it does).</p>"
    )


def _summary_html(summary: Mapping[str, Any]) -> str:
    """Scalars as table rows; nested values (parameters, per-walk results) as collapsed JSON."""
    rows = []
    for k, v in summary.items():
        if isinstance(v, (dict, list)):
            body = html.escape(json.dumps(v, indent=1, default=str))
            text = f"<details><summary>{len(v)} entries</summary><pre>{body}</pre></details>"
        else:
            text = html.escape(_fmt(v))
        rows.append([html.escape(str(k)), text])
    return _table(rows, ["item", "value"], raw=True)


def _metrics_html(metrics: Mapping[str, Any]) -> str:
    rows = [[label, _fmt(value), unit] for label, value, unit in iter_metric_rows(metrics)]
    timing = metrics.get("timing", {}) or {}
    for k, v in (timing.get("controller_diagnostics") or {}).items():
        rows.append([f"controller /diagnostics: {k}", _fmt(v), ""])
    for k in ("command_wall_period_ms_p50", "command_wall_period_ms_p99"):
        if timing.get(k) is not None:
            rows.append([k.replace("_", " "), _fmt(timing[k], ".3f"), "ms"])
    rows.append(["walk start", f"{_fmt(metrics.get('walk_start_sim_s'), '.3f')} ({metrics.get('walk_start_source')})", "s sim"])
    return _table(rows, ["metric", "value", "unit"])


def write_report(
    run_dir: str | os.PathLike[str],
    metrics: Mapping[str, Any],
    comparisons: Mapping[str, Mapping[str, Any]] | None,
    bag_path: str | os.PathLike[str],
    summary: Mapping[str, Any],
    gif_path: str | os.PathLike[str] | None = None,
    analysis: WalkAnalysis | None = None,
    render: bool = True,
    figures_dir: str | os.PathLike[str] | None = None,
) -> Path:
    """Write ``run_dir/report.html`` and return its path.

    ``metrics``: :func:`heeltoe_sim.metrics.compute_metrics` of ``bag_path`` (its
    ``plan_params`` are reused to re-analyse the bag for the plots, unless ``analysis`` is
    given).  ``comparisons``: ``{label: metrics}`` of the variant runs (e.g.
    ``{"zmp_feedback:=false": m1, "heel_toe:=false": m2}``).  ``summary``: free-form run facts
    (command, parameters, durations, exit codes...).  ``gif_path``: an existing replay GIF to
    embed; if None, ``run_dir/walk.gif`` when it exists, else (``render``) it is rendered from
    the bag.  ``figures_dir``: also write each figure as PNG there.  A bag that cannot be
    analysed still gives a report (tables, and the error in place of the figures).
    """
    out_dir = Path(run_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    bag_path = Path(bag_path)
    analysis_error = None
    if analysis is None:
        try:
            analysis = analyse_walk(bag_path, metrics.get("plan_params") or None)
        except Exception as err:  # noqa: BLE001 - report what we have
            _log.error("cannot analyse %s: %r", bag_path, err)
            analysis_error = err
    pngs = render_figures(analysis, figures_dir) if analysis is not None else {}
    if not metrics and analysis is not None:
        metrics = analysis.metrics

    gif_html = '<p class="na">no replay rendered</p>'
    if gif_path is None and (out_dir / "walk.gif").is_file():
        gif_path = out_dir / "walk.gif"
    if gif_path is None and render and analysis is not None:
        from heeltoe_sim.render import render_gif

        try:
            gif_path = render_gif(analysis.data, out_dir / "walk.gif")["path"]
        except Exception as err:  # noqa: BLE001 - the report is still useful without the replay
            _log.error("replay rendering failed: %r", err)
            gif_html = f'<p class="fail">replay rendering failed: {html.escape(repr(err))}</p>'
    if gif_path is not None and Path(gif_path).is_file():
        data = base64.b64encode(Path(gif_path).read_bytes()).decode()
        gif_html = (f'<img alt="kinematic replay" src="data:image/gif;base64,{data}"/>'
                    f'<p class="small">Kinematic replay of the recorded odometry and joint states '
                    f'(<code>{html.escape(Path(gif_path).name)}</code>, also saved next to this report).</p>')

    m = metrics
    acc = m.get("acceptance", {})
    ok = bool(acc) and all(e.get("pass") for e in acc.values())
    verdict = ('<span class="pass">&nbsp;ALL CRITERIA PASS&nbsp;</span>' if ok
               else '<span class="fail">&nbsp;NOT ALL CRITERIA PASS&nbsp;</span>')
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8"/>',
        "<title>heeltoe walk report</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>heeltoe walk report {verdict}</h1>",
        f'<p class="small">bag: <code>{html.escape(str(bag_path))}</code></p>',
        '<h2 id="summary">Run summary</h2>',
        _summary_html(summary),
        '<h2 id="acceptance">Acceptance criteria</h2>',
        _acceptance_html(m),
        '<h2 id="metrics">Metrics</h2>',
        _metrics_html(m),
    ]
    if m.get("error"):
        parts.append(f'<p class="fail">metrics failed: {html.escape(str(m["error"]))}</p>')
    if comparisons:
        parts += ['<h2 id="comparison">Comparison: heel-toe with ZMP feedback vs without feedback vs flat foot</h2>',
                  _comparison_html(m, comparisons)]
    parts += ['<h2 id="replay">Replay</h2>', gif_html]
    if analysis_error is not None:
        parts.append(f'<h2 id="figures">Figures</h2><p class="fail">the bag could not be analysed: '
                     f"{html.escape(repr(analysis_error))}</p>")
    for name, title, make in FIGURES:
        if name not in pngs:
            continue
        data = base64.b64encode(pngs[name]).decode()
        doc = html.escape((make.__doc__ or "").strip().splitlines()[0])
        parts += [f'<h2 id="fig-{name}">{html.escape(title)}</h2>', f'<p class="small">{doc}</p>',
                  f'<img class="fig" alt="{html.escape(title)}" src="data:image/png;base64,{data}"/>']
    online = online_entry(summary)
    if online is not None and analysis is not None:
        try:
            data = base64.b64encode(_png(fig_online_path(analysis, online))).decode()
            parts += ['<h2 id="fig-online-path">Online walk: commanded and walked path</h2>',
                      f'<p class="small">{html.escape((fig_online_path.__doc__ or "").strip().splitlines()[0])}</p>',
                      f'<img class="fig" alt="online path" src="data:image/png;base64,{data}"/>']
        except Exception as err:  # noqa: BLE001 - one broken plot must not lose the report
            _log.error("figure online_path failed: %r", err)
            parts.append(f'<p class="fail">online path figure failed: {html.escape(repr(err))}</p>')
    if online is not None:
        parts += ['<h2 id="path-tracking">Path tracking</h2>', _path_tracking_html(online)]
    th = m.get("thresholds", {})
    parts.append(
        '<h2 id="definitions">Definitions</h2><p class="small">'
        f"Fall: trunk tilt ≥ {_fmt(th.get('fall_tilt_deg'))}° or trunk height ≤ {_fmt(th.get('fall_height_m'))} m. "
        f"Contact: ankle F<sub>z</sub> &gt; {_fmt(th.get('contact_force_n'))} N; contact region = sole corners within "
        f"{_fmt(1e3 * th.get('contact_height_m', math.nan))} mm of the ground; support polygon = convex hull of the contact "
        f"regions; inside = within {_fmt(1e3 * th.get('polygon_tolerance_m', math.nan))} mm of it. Energy = Σ|τ·q̇|Δt over "
        "all joints during the walk. Feet pitch: + heel up (toe-off), − toe up (heel strike), from forward kinematics "
        "of the recorded joint states on the recorded base pose. See heeltoe_sim/metrics.py.</p>"
    )
    parts.append("</body></html>")
    path = out_dir / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
