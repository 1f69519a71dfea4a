"""The report's HTML tables: CSS, run summary, acceptance criteria, all metrics, the comparison
with the variant walks (``walk.py``'s variant names: :data:`VARIANT_LABELS`)."""

from __future__ import annotations

import html
import json
from collections.abc import Mapping, Sequence
from typing import Any

from heeltoe_walk.metrics import ACCEPTANCE, iter_metric_rows
from heeltoe_walk.report.formatting import fmt

# walk.py's variant names -> the parameter change they stand for
VARIANT_LABELS = {
    "heel_toe": "heel-toe (this walk)",
    "no_zmp_feedback": "zmp_feedback:=false",
    "zmp_feedback_on": "zmp_feedback:=true",
    "flat_foot": "heel_toe:=false (flat foot)",
    "thesis_pure": "thesis-pure (config/thesis.yaml)",
}

# comparison rows, one a line: label | metrics key | unit | format (the label may hold a "|")
_COMPARISON_TABLE = """
completed without a fall | completed |  |
steps completed | steps_completed |  | d
fall time (into the walk) | fall_time_s | s | .2f
ZMP RMS x | zmp_rms_x_mm | mm | .1f
ZMP RMS y | zmp_rms_y_mm | mm | .1f
ZMP inside support polygon | zmp_inside_fraction | % | pct
energy Σ|τ q̇|Δt | energy_j | J | .1f
peak knee torque | peak_knee_torque_nm | N m | .1f
knee angle range | knee_angle_range_deg | deg | .1f
walking speed | walking_speed_mps | m/s | .3f
final position error | final_position_error_m | m | .3f
toe-off pitch (max) | toe_off_max_deg | deg | .1f
heel-strike pitch (max) | heel_strike_max_deg | deg | .1f
"""
COMPARISON_ROWS: tuple[tuple[str, str, str, str], ...] = tuple(
    (label.strip(), key.strip(), unit.strip(), spec.strip())
    for label, key, unit, spec in (line.rsplit("|", 3) for line in _COMPARISON_TABLE.strip().splitlines())
)

CSS = """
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


def table(rows: Sequence[Sequence[str]], header: Sequence[str] | None = None, raw: bool = False) -> str:
    """An HTML table; cells are escaped unless ``raw``; numeric cells after the first column align right."""
    out = ["<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>")
    for row in rows:
        cells = []
        for i, c in enumerate(row):
            cls = ' class="num"' if i > 0 and looks_numeric(c) else ""
            cells.append(f"<td{cls}>{c if raw else html.escape(c)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def looks_numeric(text: str) -> bool:
    """Whether the cell text starts with a number."""
    try:
        float(text.split(" ")[0])
        return True
    except ValueError:
        return False


def acceptance_html(metrics: Mapping[str, Any]) -> str:
    """Each acceptance criterion: description, value, PASS / FAIL / n/a."""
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
            shown = f"x {fmt(value[0], '.1f')} mm, y {fmt(value[1], '.1f')} mm"
        elif name == "final_position_within_5cm":
            shown = f"{fmt(value, '.3f')} m"
        elif name == "foot_pitch_within_2deg":
            shown = f"{fmt(value, '.2f')} deg"
        else:
            shown = fmt(value)
        rows.append(
            [html.escape(e.get("description", name)), html.escape(shown), f'<span class="{cls}">&nbsp;{word}&nbsp;</span>']
        )
    return table(rows, ["criterion", "value", "result"], raw=True)


def comparison_html(metrics: Mapping[str, Any], comparisons: Mapping[str, Mapping[str, Any]]) -> str:
    """This walk against the variant walks, :data:`COMPARISON_ROWS`, with ratios to this walk."""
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
            text = fmt(v, spec) if "error" not in m or key in m else "analysis failed"
            if i > 0 and isinstance(v, (int, float)) and not isinstance(v, bool) and isinstance(base, (int, float)) \
                    and not isinstance(base, bool) and base not in (0, 0.0) and spec not in ("d", "pct"):
                text += f" (×{v / base:.2f})"
            row.append(text)
        rows.append(row)
    return table(rows, header) + (
        '<p class="small">Ratios in parentheses are relative to this walk. Variants: '
        "<code>zmp_feedback:=false/true</code> (preview control without / with the measured-ZMP "
        "feedback: whichever this walk did not use), <code>heel_toe:=false</code> (flat-foot baseline), "
        "thesis-pure (<code>walk.py --profile thesis</code>: the thesis' model end to end, every aid beyond "
        "it off; docs/results.md says where and why it falls, if it does).</p>"
    )


def summary_html(summary: Mapping[str, Any]) -> str:
    """Scalars as table rows; nested values (parameters, per-walk results) as collapsed JSON."""
    rows = []
    for k, v in summary.items():
        if isinstance(v, (dict, list)):
            body = html.escape(json.dumps(v, indent=1, default=str))
            text = f"<details><summary>{len(v)} entries</summary><pre>{body}</pre></details>"
        else:
            text = html.escape(fmt(v))
        rows.append([html.escape(str(k)), text])
    return table(rows, ["item", "value"], raw=True)


def metrics_html(metrics: Mapping[str, Any]) -> str:
    """Every metric row, the controller's last /diagnostics values, the command period, the walk start."""
    rows = [[label, fmt(value), unit] for label, value, unit in iter_metric_rows(metrics)]
    timing = metrics.get("timing", {}) or {}
    for k, v in (timing.get("controller_diagnostics") or {}).items():
        rows.append([f"controller /diagnostics: {k}", fmt(v), ""])
    for k in ("command_wall_period_ms_p50", "command_wall_period_ms_p99"):
        if timing.get(k) is not None:
            rows.append([k.replace("_", " "), fmt(timing[k], ".3f"), "ms"])
    rows.append(["walk start", f"{fmt(metrics.get('walk_start_sim_s'), '.3f')} ({metrics.get('walk_start_source')})", "s sim"])
    return table(rows, ["metric", "value", "unit"])

