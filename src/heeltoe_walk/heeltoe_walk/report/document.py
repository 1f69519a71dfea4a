"""The report document: :func:`write_report` assembles ``report.html`` from the tables, the
figures, the replay GIF and the definitions (everything inline: PNG and GIF as base64)."""

from __future__ import annotations

import base64
import html
import logging
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from heeltoe_walk.metrics import WalkAnalysis, analyse_walk
from heeltoe_walk.report.figures import FIGURES, render_figures
from heeltoe_walk.report.formatting import fmt
from heeltoe_walk.report.online import fig_online_path, online_entry, path_tracking_html
from heeltoe_walk.report.plotting import png
from heeltoe_walk.report.tables import CSS, acceptance_html, comparison_html, metrics_html, summary_html

_log = logging.getLogger(__name__)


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

    ``metrics``: :func:`heeltoe_walk.metrics.compute_metrics` of ``bag_path`` (its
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
    gif_html = _replay_html(out_dir, gif_path, analysis if render else None)

    m = metrics
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8"/>',
        "<title>heeltoe walk report</title>",
        f"<style>{CSS}</style></head><body>",
        f"<h1>heeltoe walk report {_verdict(m)}</h1>",
        f'<p class="small">bag: <code>{html.escape(str(bag_path))}</code></p>',
        '<h2 id="summary">Run summary</h2>',
        summary_html(summary),
        '<h2 id="acceptance">Acceptance criteria</h2>',
        acceptance_html(m),
        '<h2 id="metrics">Metrics</h2>',
        metrics_html(m),
    ]
    if m.get("error"):
        parts.append(f'<p class="fail">metrics failed: {html.escape(str(m["error"]))}</p>')
    if comparisons:
        parts += ['<h2 id="comparison">Comparison: heel-toe with ZMP feedback vs without feedback vs flat foot</h2>',
                  comparison_html(m, comparisons)]
    parts += ['<h2 id="replay">Replay</h2>', gif_html]
    if analysis_error is not None:
        parts.append(f'<h2 id="figures">Figures</h2><p class="fail">the bag could not be analysed: '
                     f"{html.escape(repr(analysis_error))}</p>")
    for name, title, make in FIGURES:
        if name in pngs:
            parts += _figure_section(f"fig-{name}", title, make, pngs[name], title)
    parts += _online_sections(summary, analysis)
    parts += [_definitions_html(m.get("thresholds", {})), "</body></html>"]
    path = out_dir / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


def _verdict(m: Mapping[str, Any]) -> str:
    acc = m.get("acceptance", {})
    ok = bool(acc) and all(e.get("pass") for e in acc.values())
    return ('<span class="pass">&nbsp;ALL CRITERIA PASS&nbsp;</span>' if ok
            else '<span class="fail">&nbsp;NOT ALL CRITERIA PASS&nbsp;</span>')


def _replay_html(out_dir: Path, gif_path: str | os.PathLike[str] | None, render_from: WalkAnalysis | None) -> str:
    """The replay GIF inline: ``gif_path``, else ``out_dir/walk.gif`` when it exists, else one
    rendered from ``render_from``'s data (when given)."""
    gif_html = '<p class="na">no replay rendered</p>'
    if gif_path is None and (out_dir / "walk.gif").is_file():
        gif_path = out_dir / "walk.gif"
    if gif_path is None and render_from is not None:
        from heeltoe_walk.render import render_gif

        try:
            gif_path = render_gif(render_from.data, out_dir / "walk.gif")["path"]
        except Exception as err:  # noqa: BLE001 - the report is still useful without the replay
            _log.error("replay rendering failed: %r", err)
            gif_html = f'<p class="fail">replay rendering failed: {html.escape(repr(err))}</p>'
    if gif_path is not None and Path(gif_path).is_file():
        data = base64.b64encode(Path(gif_path).read_bytes()).decode()
        gif_html = (f'<img alt="kinematic replay" src="data:image/gif;base64,{data}"/>'
                    f'<p class="small">Kinematic replay of the recorded odometry and joint states '
                    f'(<code>{html.escape(Path(gif_path).name)}</code>, also saved next to this report).</p>')
    return gif_html


def _figure_section(anchor: str, title: str, make: Callable[..., Any], data: bytes, alt: str) -> list[str]:
    """Heading, the first docstring line of the figure function ``make``, the PNG inline."""
    b64 = base64.b64encode(data).decode()
    doc = html.escape((make.__doc__ or "").strip().splitlines()[0])
    return [f'<h2 id="{anchor}">{html.escape(title)}</h2>', f'<p class="small">{doc}</p>',
            f'<img class="fig" alt="{html.escape(alt)}" src="data:image/png;base64,{b64}"/>']


def _online_sections(summary: Mapping[str, Any], analysis: WalkAnalysis | None) -> list[str]:
    """For an online walk: the commanded / walked path figure and the path-tracking table."""
    online = online_entry(summary)
    if online is None:
        return []
    parts: list[str] = []
    if analysis is not None:
        try:
            parts += _figure_section("fig-online-path", "Online walk: commanded and walked path", fig_online_path,
                                     png(fig_online_path(analysis, online)), "online path")
        except Exception as err:  # noqa: BLE001 - one broken plot must not lose the report
            _log.error("figure online_path failed: %r", err)
            parts.append(f'<p class="fail">online path figure failed: {html.escape(repr(err))}</p>')
    return parts + ['<h2 id="path-tracking">Path tracking</h2>', path_tracking_html(online)]


def _definitions_html(th: Mapping[str, Any]) -> str:
    """The definitions of the numbers, with the thresholds the metrics used."""
    return (
        '<h2 id="definitions">Definitions</h2><p class="small">'
        f"Fall: trunk tilt ≥ {fmt(th.get('fall_tilt_deg'))}° or trunk height ≤ {fmt(th.get('fall_height_m'))} m. "
        f"Contact: ankle F<sub>z</sub> &gt; {fmt(th.get('contact_force_n'))} N; contact region = sole corners within "
        f"{fmt(1e3 * th.get('contact_height_m', math.nan))} mm of the ground; support polygon = convex hull of the contact "
        f"regions; inside = within {fmt(1e3 * th.get('polygon_tolerance_m', math.nan))} mm of it. Energy = Σ|τ·q̇|Δt over "
        "all joints during the walk. Feet pitch: + heel up (toe-off), − toe up (heel strike), from forward kinematics "
        "of the recorded joint states on the recorded base pose. See heeltoe_walk/metrics/__init__.py.</p>"
    )
