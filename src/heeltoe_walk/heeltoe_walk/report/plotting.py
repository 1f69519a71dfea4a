"""Matplotlib plumbing shared by the report figures: the Agg figure, PNG bytes, the side colours,
the walk-start / fall markers of a time axis, the actual footprints and the top-view frame.

Matplotlib is used through ``Figure`` + the Agg canvas only (no pyplot, no global backend).
"""

from __future__ import annotations

import io
from typing import Any

from heeltoe_msgs_py.contract import SIDES
from heeltoe_walk.metrics import WalkAnalysis, contact_intervals

SIDE_COLOR = {"l_": "#d0502e", "r_": "#3a6fd8"}
SIDE_NAME = {"l_": "left", "r_": "right"}


def figure(width: float, height: float) -> Any:
    """A constrained-layout ``Figure`` of ``width`` x ``height`` inches on an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def subplots(width: float, height: float, rows: int, cols: int) -> tuple[Any, list[Any]]:
    """:func:`figure` with a ``rows`` x ``cols`` grid of axes (row by row)."""
    fig = figure(width, height)
    return fig, [fig.add_subplot(rows, cols, i + 1) for i in range(rows * cols)]


def png(fig: Any) -> bytes:
    """The figure as PNG bytes (90 dpi)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def vlines(ax: Any, a: WalkAnalysis) -> None:
    """The walk start (t = 0) and, after a fall, the fall time on a time axis."""
    ax.axvline(0.0, color="0.6", lw=0.8, ls=":")
    if a.fall_time is not None:
        ax.axvline(a.fall_time - a.t0, color="crimson", lw=1.2, ls="--", label="fall")


def time_axis(ax: Any, a: WalkAnalysis, ylabel: str, legend: dict[str, Any] | None = None, clip: bool = False) -> None:
    """Finish a time axis (seconds since the walk start): start / fall lines, label, grid, the
    legend (``legend``: its keyword arguments) and, with ``clip``, the walk window ± 0.5 s."""
    vlines(ax, a)
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.3)
    if legend is not None:
        ax.legend(**legend)
    if clip:
        ax.set_xlim(-0.5, a.t_end - a.t0 + 0.5)


def add_footprints(ax: Any, a: WalkAnalysis, alpha: float, label: str) -> None:
    """The actual footprint of every contact (the sole corners at mid-contact), one legend entry
    per foot: ``label`` with ``{side}`` replaced by left / right."""
    from matplotlib.patches import Polygon

    for s in SIDES:
        first = True
        for i0, i1 in contact_intervals(a.contact[s], a.data.js_t):
            c = a.corners[s][(i0 + i1) // 2][:, :2]
            ax.add_patch(Polygon(c, closed=True, fc=SIDE_COLOR[s], ec=SIDE_COLOR[s], alpha=alpha,
                                 label=label.format(side=SIDE_NAME[s]) if first else None))
            first = False


def top_view(ax: Any, title: str, legend_y: float, ncol: int) -> None:
    """Finish an XY (odom, top view) axis: equal aspect, labels, title, grid, legend below."""
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m] (left +)")
    ax.set_title(title)
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, legend_y), fontsize=7, ncol=ncol)
