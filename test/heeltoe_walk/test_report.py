"""The walk report and the replay GIF, on a synthetic heel-toe walk bag (see test_metrics.py)."""

from __future__ import annotations

import base64
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from test_metrics import synthetic_walk, write_synthetic_walk

from heeltoe_model.robot import load_robot
from heeltoe_walk import metrics as mt
from heeltoe_walk import render, report
from heeltoe_walk.bag import BagWriter

SECTIONS = ("summary", "acceptance", "metrics", "comparison", "replay", "fig-xy", "fig-zmp", "fig-trunk",
            "fig-joints", "fig-pitch", "fig-timing", "definitions")


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    walk = synthetic_walk(load_robot(), n_steps=2, step_time=0.8, start_time=0.4, end_time=0.4)
    out = tmp_path_factory.mktemp("run")
    bag = write_synthetic_walk(out / "walk.mcap", walk, t0=0.5, zmp_offset=(0.025, 0.0))
    analysis = mt.analyse_walk(bag, walk.params)
    m = analysis.metrics
    comparisons = {"zmp_feedback:=false": dict(m, zmp_rms_x_mm=2 * m["zmp_rms_x_mm"]),
                   "heel_toe:=false": dict(m, energy_j=1.5 * m["energy_j"], toe_off_max_deg=0.0)}
    path = report.write_report(out, m, comparisons, bag, {"command": "walk.py --test", "n_steps": 2},
                               analysis=analysis, figures_dir=out / "figures")
    return {"dir": out, "bag": bag, "path": path, "html": path.read_text(), "metrics": m, "analysis": analysis}


def _strip_data(html: str) -> str:
    return re.sub(r"data:image/(png|gif);base64,[A-Za-z0-9+/=]+", "data:...", html)


def test_report_is_self_contained(run: dict[str, Any]) -> None:
    """report.html references nothing outside itself: every src/href is a data URI or an anchor,
    no scripts, stylesheets or url() loads, no http(s) address anywhere."""
    text = _strip_data(run["html"])
    refs = re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', text)
    assert refs and all(r.startswith("data:") or r.startswith("#") for r in refs)
    assert "<script" not in text and "<link" not in text and "url(" not in text
    assert "http://" not in text and "https://" not in text


def test_report_has_every_section_and_embedded_images_decode(run: dict[str, Any]) -> None:
    """Every section is present; each embedded image is a valid PNG (6 figures) or the GIF."""
    html = run["html"]
    for section in SECTIONS:
        assert f'id="{section}"' in html, section
    pngs = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", html)
    gifs = re.findall(r"data:image/gif;base64,([A-Za-z0-9+/=]+)", html)
    assert len(pngs) == len(report.FIGURES) == 6 and len(gifs) == 1
    for data in pngs:
        assert base64.b64decode(data)[:8] == b"\x89PNG\r\n\x1a\n"
    assert base64.b64decode(gifs[0])[:6] in (b"GIF87a", b"GIF89a")
    assert sorted(p.name for p in (run["dir"] / "figures").iterdir()) == sorted(f"{n}.png" for n, _, _ in report.FIGURES)


def test_acceptance_and_comparison_tables_reflect_the_metrics(run: dict[str, Any]) -> None:
    """The acceptance table marks the 25 mm ZMP offset FAIL and the completed steps PASS; the comparison
    table has one column per variant with ratios to this walk."""
    html = _strip_data(run["html"])
    acc = html[html.index('id="acceptance"'):html.index('id="metrics"')]
    rows = re.findall(r"<tr><td>(.*?)</td>.*?class=\"(pass|fail|na)\"", acc)
    result = {desc: cls for desc, cls in rows}
    assert result["ZMP tracking RMS &lt;= 20 mm per axis"] == "fail"
    assert result["all planned steps completed without a fall"] == "pass"
    comp = html[html.index('id="comparison"'):html.index('id="replay"')]
    for header in ("this walk", "zmp_feedback:=false", "heel_toe:=false"):
        assert f"<th>{header}</th>" in comp
    assert "(×2.00)" in comp and "(×1.50)" in comp
    assert "NOT ALL CRITERIA PASS" in html


def test_gif_is_written_with_many_frames(run: dict[str, Any]) -> None:
    """The replay GIF next to the report is 320x240 and animates (more than one frame)."""
    gif = run["dir"] / "walk.gif"
    with Image.open(gif) as im:
        assert im.size == (320, 240)
        assert im.n_frames > 1


def test_replay_frames_follow_the_walk(run: dict[str, Any]) -> None:
    """One frame per 1/fps of sim time, and the robot moves: the first and a mid-walk frame differ."""
    d = run["analysis"].data
    frames = render.render_frames(d, fps=4, width=96, height=72, footprints=False)
    span = float(d.odom_t[-1] - d.odom_t[0])
    assert len(frames) == int(np.floor(span * 4 + 1e-9)) + 1
    assert frames[0].shape == (72, 96, 3) and frames[0].dtype == np.uint8
    assert np.abs(frames[0].astype(int) - frames[len(frames) // 2].astype(int)).sum() > 0


def test_render_refuses_a_bag_without_odometry(tmp_path: Path) -> None:
    """A bag with no /heeltoe_sim/odom raises RenderError naming the topic."""
    path = tmp_path / "empty.mcap"
    with BagWriter(path) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    with pytest.raises(render.RenderError, match="/heeltoe_sim/odom"):
        render.render_gif(path, tmp_path / "x.gif")


def test_a_bag_that_cannot_be_analysed_still_gives_a_report(tmp_path: Path) -> None:
    """With no odometry in the bag, write_report still writes report.html, naming the error and
    marking the run as not passing."""
    path = tmp_path / "broken.mcap"
    with BagWriter(path) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    out = report.write_report(tmp_path, {"error": "MetricsError('no odometry')"}, None, path, {"ok": False})
    html = out.read_text()
    assert "could not be analysed" in html and "/heeltoe_sim/odom" in html
    assert "NOT ALL CRITERIA PASS" in html and 'id="acceptance"' in html


def test_online_walk_report_has_the_path_figure_and_tracking_table(run: dict[str, Any], tmp_path: Path) -> None:
    """An online walk's summary (walk.py's ``online`` entry) adds the top view of commanded and
    walked path with the rotated footprints, and the path-tracking figures; a fixed walk has neither."""
    online = {"goal": [2.0, 0.0, 0.0], "goal_at": [[11.0, 11.02, 2.0, 2.0, 1.5708]],
              "cmd_vel": [[3.0, 0.2, 0.0, 0.2], [6.0, 0.0, 0.0, 0.0]], "final_pose": [1.98, 1.97, 1.56],
              "path_tracking": {"goal": [2.0, 2.0, 1.5708], "goal_error_m": 0.036, "goal_heading_error_deg": 0.6}}
    summary = {"walks": {"heel_toe": {"online": online}}}
    path = report.write_report(tmp_path, run["metrics"], None, run["bag"], summary, analysis=run["analysis"], render=False)
    text = path.read_text()
    assert 'id="fig-online-path"' in text and 'id="path-tracking"' in text and "goal_error_m" in text
    assert len(re.findall(r"data:image/png;base64,", text)) == len(report.FIGURES) + 1
    assert 'id="fig-online-path"' not in run["html"]
    paths = report.commanded_paths(online, t_end=8.0)
    assert paths["goals"].tolist() == [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 1.5708]]
    assert paths["cmd_vel"][-1, 0] == pytest.approx(8.0) and paths["cmd_vel"][-1, 3] == pytest.approx(0.6)
    fig = report.fig_online_path(run["analysis"], online)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert {"commanded: /cmd_vel integrated", "commanded: goal poses", "walked: trunk (odom)"} <= set(labels)
    assert any("footprint" in lab for lab in labels)
