"""The online-walk part of the report: the ``online`` entry of walk.py's summary, the commanded
paths (goal poses, integrated ``/cmd_vel``), the top-view path figure and the path-tracking table."""

from __future__ import annotations

import html
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from heeltoe_walk.metrics import WalkAnalysis
from heeltoe_walk.report.formatting import fmt
from heeltoe_walk.report.plotting import add_footprints, subplots, top_view
from heeltoe_walk.report.tables import table


def online_entry(summary: Mapping[str, Any]) -> Mapping[str, Any] | None:
    """The ``online`` entry of walk.py's summary (its main walk), or None for a fixed walk."""
    walks = summary.get("walks") if isinstance(summary, Mapping) else None
    main = walks.get("heel_toe") if isinstance(walks, Mapping) else None
    online = main.get("online") if isinstance(main, Mapping) else summary.get("online")
    return online if isinstance(online, Mapping) and online else None


def commanded_paths(online: Mapping[str, Any], t_end: float) -> dict[str, np.ndarray]:
    """The commanded paths of an online walk: ``goals`` (rows x, y, ψ: the start, then each goal
    pose in the order given) and ``cmd_vel`` (rows t, x, y, ψ: the /cmd_vel schedule integrated
    from the origin, :func:`heeltoe_walk.path_tracking.integrate_cmd_vel`); only those it has."""
    from heeltoe_walk.path_tracking import goal_path, integrate_cmd_vel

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
    d = a.data
    fig, (ax,) = subplots(8, 6.5, 1, 1)
    add_footprints(ax, a, 0.3, "{side} footprint (actual, mid-contact)")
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
    top_view(ax, "Online walk: commanded and walked path, footprints (odom, top view)", -0.1, 2)
    return fig


def path_tracking_html(online: Mapping[str, Any]) -> str:
    """The path-tracking figures of the summary's ``online`` entry as a table."""
    pt = online.get("path_tracking") or {}
    if not pt:
        return '<p class="na">no path-tracking figures in the summary</p>'
    return table([(html.escape(str(k)), html.escape(fmt(v) if not isinstance(v, (list, tuple))
                                                    else ", ".join(fmt(x) for x in v))) for k, v in pt.items()],
                  header=("figure", "value"), raw=True)
