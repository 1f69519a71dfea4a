"""The walk report: one self-contained ``report.html`` (plots as base64 PNG, the GIF inline).

Sections: run summary; acceptance criteria (pass/fail); all metrics; the comparison with the
``zmp_feedback:=false`` and flat-foot (``heel_toe:=false``) runs when given; the replay GIF;
figures -- XY view (planned and actual footprints, actual support polygons, planned /
controller-reference / measured ZMP, trunk path), ZMP x and y against time with the bounds of
the actual support polygon, trunk reference vs actual (x, y, z), the 12 joint angles (measured,
commanded, planned), sole pitch with heel strikes and toe-offs (planned vs actual), and control
loop timing.  Definitions of every number: :mod:`heeltoe_walk.metrics`.

Modules: :mod:`.document` (:func:`write_report`, the page), :mod:`.figures` (one function per
figure, :func:`render_figures`), :mod:`.online` (online walks: commanded paths, path figure and
table), :mod:`.tables` (the HTML tables and CSS), :mod:`.plotting` (Agg figure, PNG, shared axis
finishing: time axes, footprints, top view), :mod:`.formatting` (values as text).  Every public
name is re-exported here.
"""

from __future__ import annotations

from heeltoe_walk.report.document import write_report
from heeltoe_walk.report.figures import (
    FIGURES,
    fig_foot_pitch,
    fig_joints,
    fig_timing,
    fig_trunk,
    fig_xy,
    fig_zmp_time,
    render_figures,
)
from heeltoe_walk.report.formatting import fmt
from heeltoe_walk.report.online import commanded_paths, fig_online_path, online_entry, path_tracking_html
from heeltoe_walk.report.plotting import SIDE_COLOR, SIDE_NAME, figure, png
from heeltoe_walk.report.tables import COMPARISON_ROWS, CSS, VARIANT_LABELS

# the names these helpers had when the report was one module
_fmt = fmt
_figure = figure
_png = png

__all__ = [
    "COMPARISON_ROWS",
    "CSS",
    "FIGURES",
    "SIDE_COLOR",
    "SIDE_NAME",
    "VARIANT_LABELS",
    "commanded_paths",
    "fig_foot_pitch",
    "fig_joints",
    "fig_online_path",
    "fig_timing",
    "fig_trunk",
    "fig_xy",
    "fig_zmp_time",
    "figure",
    "fmt",
    "online_entry",
    "path_tracking_html",
    "png",
    "render_figures",
    "write_report",
]
