"""End to end: `walk.py` walks heel-toe in closed loop, headless, in lockstep, and leaves its report.

One module-scoped run of `walk.py --steps 4` (with the three comparison walks) is shared by the
assertions below; a second, shorter run checks determinism.  The acceptance criteria are the
issue's (table 7.1 gait, 4 heel-toe steps to keep `make test` short).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from heeltoe_msgs_py.contract import ALL_TOPICS

ROOT = Path(__file__).resolve().parents[2]
STEPS = 4


def _walk(out: Path, domain_id: int, *extra: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env["HEELTOE_DOMAIN_ID"] = str(domain_id)
    return subprocess.run(
        [sys.executable, str(ROOT / "walk.py"), "--steps", str(STEPS), "--out", str(out), "--quiet", *extra],
        env=env, capture_output=True, text=True, timeout=timeout, cwd=ROOT,
    )


@pytest.fixture(scope="module")
def walk_run(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> tuple[subprocess.CompletedProcess[str], Path]:
    out = tmp_path_factory.mktemp("runs")
    proc = _walk(out, domain_id)
    run_dir = (out / "latest").resolve()
    return proc, run_dir


@pytest.fixture(scope="module")
def summary(walk_run) -> dict:
    proc, run_dir = walk_run
    path = run_dir / "summary.json"
    assert path.is_file(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(path.read_text())


def test_zmp_tracking_rms_x_within_20mm(summary) -> None:
    """ZMP tracking RMS (measured vs reference) in x <= 20 mm."""
    m = summary["metrics"]
    assert m["zmp_rms_x_mm"] <= 20.0, m["zmp_rms_x_mm"]


def test_zmp_tracking_rms_y_within_20mm(summary) -> None:
    """ZMP tracking RMS (measured vs reference) in y <= 20 mm."""
    m = summary["metrics"]
    assert m["zmp_rms_y_mm"] <= 20.0, m["zmp_rms_y_mm"]


def test_walk_py_stops_every_node_cleanly_and_says_why(walk_run, summary) -> None:
    """Every node exits 0 when walk.py stops it; the exit code and the one-line reason agree with the summary."""
    proc, _ = walk_run
    for name, w in summary["walks"].items():
        assert all(code == 0 for code in w["exit_codes"].values()), (name, w["exit_codes"])
    assert (proc.returncode == 0) == bool(summary["ok"])
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith("walk succeeded" if summary["ok"] else "walk FAILED"), last
    assert summary["reason"] and summary["reason"] in last


def test_run_leaves_report_gif_and_bag_with_every_topic(walk_run, summary) -> None:
    """report.html, walk.gif and walk.mcap are written; the bag opens and holds every contract topic."""
    _, run_dir = walk_run
    from heeltoe_msgs_py.bag import read_bag

    assert (run_dir / "report.html").stat().st_size > 10_000
    assert (run_dir / "walk.gif").stat().st_size > 10_000
    data = read_bag(run_dir / "walk.mcap")
    missing = [t.name for t in ALL_TOPICS if t.name != "/heeltoe_sim/push" and not data.get(t.name)]
    assert not missing, f"bag lacks {missing}"
    html = (run_dir / "report.html").read_text()
    assert ("zmp_feedback:=false" in html or "zmp_feedback:=true" in html) and "flat foot" in html


def test_comparison_walks_ran(summary) -> None:
    """The flipped-zmp_feedback and flat-foot walks ran and their metrics (or why not) are in the summary."""
    feedback_variant = "no_zmp_feedback" if "no_zmp_feedback" in summary["walks"] else "zmp_feedback_on"
    for name in (feedback_variant, "flat_foot"):
        w = summary["walks"][name]
        assert w["reason"], w
        # the flat-foot baseline may be refused by the planner (out of the legs' reach at 0.6 m
        # steps): then it has no recording, and says so
        assert "energy_j" in w["metrics"] or not w["ok"], w


def test_the_thesis_pure_walk_ran_through_the_nodes_and_the_report_shows_its_figures(walk_run, summary) -> None:
    """walk.py's thesis-pure comparison (config/thesis.yaml, the same profile as --profile thesis) ran
    through the three nodes with the thesis' model -- the planner published its three-mass trunk
    (three_mass trunk model, no whole-body correction), the controller took that plan with the thesis'
    D and eigenvector Riccati method -- and the report's thesis-pure column shows its summary figures
    (or its fall time)."""
    import html as html_mod
    import re

    w = summary["walks"]["thesis_pure"]
    assert w["reason"], w
    p = w["parameters"]
    assert p["planner"]["whole_body_iterations"] == 0 and p["planner"]["rest_correction"] is False
    assert p["controller"]["plan_zmp_model"] == "three_mass" and p["controller"]["output_row"] == "thesis"
    assert p["controller"]["riccati"] == "eigen" and p["controller"]["ankle_damping"] == 0.0
    diag = w["controller_diagnostics"]
    assert int(float(diag["plans_taken"])) >= 1 and "contradicts" not in str(diag.get("plan_status", "")), diag
    m = w["metrics"]
    assert "zmp_rms_x_mm" in m, m
    _, run_dir = walk_run
    page = html_mod.unescape((run_dir / "report.html").read_text())
    assert "thesis-pure (config/thesis.yaml)" in page
    header = re.search(r"<tr>(?:(?!</tr>).)*thesis-pure \(config/thesis\.yaml\)(?:(?!</tr>).)*</tr>", page, re.S)
    assert header is not None
    col = [c for c in re.findall(r"<th>(.*?)</th>", header.group(0))].index("thesis-pure (config/thesis.yaml)")
    rows = {}
    for row in re.findall(r"<tr>(.*?)</tr>", page[header.end():], re.S):
        cells = re.findall(r"<td[^>]*>(.*?)</td>", row, re.S)
        if len(cells) > col:
            rows.setdefault(cells[0], cells[col])
    assert rows["ZMP RMS x"].startswith(f"{m['zmp_rms_x_mm']:.1f}"), rows["ZMP RMS x"]
    assert rows["ZMP RMS y"].startswith(f"{m['zmp_rms_y_mm']:.1f}"), rows["ZMP RMS y"]
    assert rows["completed without a fall"] == ("yes" if m["completed"] else "no")
    if m.get("fall_time_s") is not None:
        assert rows["fall time (into the walk)"].startswith(f"{m['fall_time_s']:.2f}")


# summary.json metrics that measure the wall clock or the recording's length (walk.py stops the
# nodes some wall time after the walk is done), not the physics; every other metric must be equal
WALL_CLOCK_METRICS = ("timing", "real_time_factor", "message_counts")
DETERMINISM_PUSH = "5.15:30,0"  # 3 N s forward at mid single support of step 2: the push is tick-exact too


def test_two_lockstep_walks_are_identical(tmp_path: Path, domain_id: int) -> None:
    """Determinism: the same lockstep walk (with a push) twice gives bit-identical /joint_states and
    odometry over the walk, and every physical metric of summary.json equal (only the wall-clock
    ones, WALL_CLOCK_METRICS, may differ)."""
    import numpy as np

    from heeltoe_msgs_py.recorder_node import read_bag_rclpy

    runs = []
    for name in ("a", "b"):
        proc = _walk(tmp_path / name, domain_id, "--no-compare", "--no-gif", "--push", DETERMINISM_PUSH)
        run_dir = (tmp_path / name / "latest").resolve()
        runs.append((proc, json.loads((run_dir / "summary.json").read_text()),
                     read_bag_rclpy(run_dir / "walk.mcap", topics=["/joint_states", "/heeltoe_sim/odom"])))
    (p1, s1, b1), (p2, s2, b2) = runs
    assert p1.returncode == p2.returncode and s1["ok"] == s2["ok"], (s1["reason"], s2["reason"])
    m1 = {k: v for k, v in s1["metrics"].items() if k not in WALL_CLOCK_METRICS}
    m2 = {k: v for k, v in s2["metrics"].items() if k not in WALL_CLOCK_METRICS}
    assert m1.keys() == m2.keys() and len(m1) > 20, sorted(set(m1) ^ set(m2))
    same = lambda a, b: json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)  # noqa: E731 (NaN == NaN)
    differ = {k: (m1[k], m2[k]) for k in m1 if not same(m1[k], m2[k])}
    assert not differ, f"metrics differ: {differ}"
    assert m1["walk_start_sim_s"] == 3.0

    # the walk window (the recording runs on after it for as long as walk.py takes to stop)
    t0_ns = round(m1["walk_start_sim_s"] * 1e9)
    t1_ns = round((m1["walk_start_sim_s"] + m1["evaluated_until_s"]) * 1e9)
    n_ticks = (t1_ns - t0_ns) // 5_000_000 + 1

    def by_stamp(msgs, field):  # the last episode (after walk.py's reset), over the walk
        out = {}
        for _, m in msgs:
            t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            out[t] = field(m)
        return {t: v for t, v in out.items() if t0_ns <= t <= t1_ns}

    for topic, field in (("/joint_states", lambda m: tuple(m.position) + tuple(m.velocity)),
                         ("/heeltoe_sim/odom", lambda m: (m.pose.pose.position.x, m.pose.pose.position.y,
                                                          m.pose.pose.position.z, m.pose.pose.orientation.w))):
        a, b = by_stamp(b1[topic], field), by_stamp(b2[topic], field)
        common = sorted(set(a) & set(b))
        assert len(common) == len(a) == len(b) == n_ticks, (topic, len(common), len(a), len(b), n_ticks)
        diff = [t for t in common if a[t] != b[t]]
        assert not diff, f"{topic}: {len(diff)} of {len(common)} samples differ, first at t = {diff[0] * 1e-9:.3f} s"
        assert np.isfinite(np.array([a[t] for t in common])).all()


@pytest.mark.parametrize(
    "param",
    ["planner.step_length:=0.5", "planner.step_time:=1.2", "planner.double_support_ratio:=0.2"],
)
def test_other_gaits_walk_too(param: str, tmp_path: Path, domain_id: int) -> None:
    """Gaits besides table 7.1 walk heel-toe too: all steps, no fall, within 5 cm of the planned end point."""
    proc = _walk(tmp_path, domain_id, "--no-compare", "--no-gif", "--param", param)
    s = json.loads(((tmp_path / "latest").resolve() / "summary.json").read_text())
    assert proc.returncode == 0, s.get("reason")
    m = s["metrics"]
    assert m["completed"] and m["steps_completed"] == STEPS
    assert m["final_position_error_m"] <= 0.05
    assert m["toe_off_max_deg"] > 20.0
