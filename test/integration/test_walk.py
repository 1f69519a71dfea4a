"""End to end: `walk.py` walks heel-toe in closed loop, headless, in lockstep, and leaves its report.

One module-scoped run of `walk.py --steps 4` (with the three comparison walks, the report and the
GIF) is shared by the assertions on the table 7.1 walk; a second module-scoped run, lockstep without
comparison walks or report and in another gait (OTHER_GAIT), shows that gait walks too and is the
reference of a third, the same walk through a misbehaving lockstep relay and (where the machine can
create network namespaces) across two of them, which must be bit-identical to it.  4 heel-toe steps
to keep `make test` short.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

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


# issue #16, on this walk (the shipped yaml's trunk state estimator and nominal sensor noise; it was a
# walk of its own in test_realism_walk.py, with these two parameters set explicitly)
DRIFT_FINAL_M = 0.01  # [m] estimator position error at the end of the 4-step walk
DRIFT_MAX_M = 0.015  # [m] at any tick of the walk
ORIENTATION_RMS_DEG = 0.3


def test_estimator_with_nominal_noise_meets_every_walk_criterion(summary) -> None:
    """With the trunk state estimator (not the ground truth) in the loop and the nominal sensor
    noise on, the walk passes every criterion of the acceptance table."""
    p = summary["walks"]["heel_toe"]["parameters"]
    assert p["sim"]["sensor_profile"] == "nominal" and p["controller"]["trunk_state_source"] == "estimator", p
    assert summary["ok"], summary["reason"]
    failed = {k: v for k, v in summary["metrics"]["acceptance"].items() if not v["pass"]}
    assert not failed, failed


def test_estimator_drift_over_the_walk_is_bounded(summary) -> None:
    """The estimator's drift against the ground truth over the walk (measured with absolute
    anchors: 2.8 mm at the end, 3.0 mm max, orientation RMS 0.06 deg)."""
    p = summary["walks"]["heel_toe"]["parameters"]
    assert p["sim"]["sensor_profile"] == "nominal" and p["controller"]["trunk_state_source"] == "estimator", p
    est = summary["metrics"]["estimation"]
    assert est is not None and est["samples"] > 100, est
    assert est["drift_final_m"] <= DRIFT_FINAL_M, est
    assert est["drift_max_m"] <= DRIFT_MAX_M, est
    assert est["orientation_rms_deg"] <= ORIENTATION_RMS_DEG, est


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
    from heeltoe_walk.bag import read_bag

    assert (run_dir / "report.html").stat().st_size > 10_000
    assert (run_dir / "walk.gif").stat().st_size > 10_000
    data = read_bag(run_dir / "walk.mcap")
    # nothing pushes this walk; the trunk estimate is published only when the estimator is the
    # controller's trunk state source (config/controller.yaml's default since issue #16; not
    # required here, so that an odom walk passes too: the estimator tests above check it)
    unsent = ("/heeltoe_sim/push", "/heeltoe_controller/odom")
    missing = [t.name for t in ALL_TOPICS if t.name not in unsent and not data.get(t.name)]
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


def test_summary_parameters_are_read_back_from_the_nodes(summary) -> None:
    """summary.json's parameters are what the nodes report: per node exactly the names it declares
    (rclpy's own included, which neither a yaml nor walk.py sets), with the values the yaml,
    --steps and walk.py's couplings asked for; a comparison walk that ran has its variant's value."""
    from heeltoe_controller.node import parameter_names as controller_names
    from heeltoe_model.robot import default_robot_config_path
    from heeltoe_planner.node import parameter_names as planner_names
    from heeltoe_sim.node import parameter_names as sim_names

    names = {"sim": sim_names(), "planner": planner_names(), "controller": controller_names()}
    main = summary["walks"]["heel_toe"]
    assert "parameters_error" not in main, main["parameters_error"]
    p = main["parameters"]
    assert {k: sorted(v) for k, v in p.items()} == {k: sorted(v) for k, v in names.items()}
    assert p["planner"]["n_steps"] == STEPS and p["planner"]["robot_config"] == str(default_robot_config_path())
    assert p["controller"]["autostart"] is True and p["controller"]["start_delay"] == 3.0
    assert p["controller"]["zmp_feedback_gain"] == 0.3  # config/controller.yaml
    assert p["sim"]["stand_height"] == p["planner"]["trunk_height"]
    assert p["sim"]["control_rate_hz"] == p["controller"]["rate_hz"]
    assert p["sim"]["use_sim_time"] is False and p["controller"]["use_sim_time"] is True
    assert all(p[k]["strict_parameters"] is True for k in names)
    for name, w in summary["walks"].items():
        if name != "heel_toe" and "parameters_error" not in w:
            p2 = w["parameters"]
            variant = (p2["planner"]["heel_toe"] is False or p2["controller"]["zmp_feedback"] is False
                       or p2["planner"]["whole_body_iterations"] == 0)  # thesis_pure
            assert variant, (name, w["overrides"])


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
# the determinism walks are in a gait besides table 7.1 (shorter, slower steps, twice the double
# support), so that the reference walk also shows that another gait walks heel-toe
OTHER_GAIT = ("planner.step_length:=0.5", "planner.step_time:=1.2", "planner.double_support_ratio:=0.2")
DETERMINISM_PUSH = "5.15:30,0"  # 3 N s forward in single support of step 2: the push is tick-exact too
# the second walk goes through a misbehaving link (tools/lockstep_relay.py): each lockstep message
# kind dropped, duplicated and delayed past the sim's re-send interval once, in walking ticks
RELAY_IMPAIRMENTS = "drop:obs@3.5,drop:cmd@4.0,dup:obs@4.5,dup:cmd@5.0,delay:obs@5.5:0.3,delay:cmd@6.0:0.3"


def _lockstep_walk(out: Path, domain_id: int, *extra: str, prefix: tuple[str, ...] = (),
                   env: dict[str, str] | None = None) -> tuple[subprocess.CompletedProcess[str], dict, dict, Path]:
    """The determinism walk (4 steps of OTHER_GAIT, DETERMINISM_PUSH): its process, summary, bag and run dir."""
    from heeltoe_walk.ros.recorder import read_bag_rclpy

    full_env = dict(os.environ, HEELTOE_DOMAIN_ID=str(domain_id), **(env or {}))
    proc = subprocess.run(
        [*prefix, sys.executable, str(ROOT / "walk.py"), "--steps", str(STEPS), "--out", str(out), "--quiet",
         "--no-compare", "--no-report", "--push", DETERMINISM_PUSH, *(a for p in OTHER_GAIT for a in ("--param", p)),
         *extra],
        env=full_env, capture_output=True, text=True, timeout=600, cwd=ROOT,
    )
    run_dir = (out / "latest").resolve()
    summary_path = run_dir / "summary.json"
    assert summary_path.is_file(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return (proc, json.loads(summary_path.read_text()),
            read_bag_rclpy(run_dir / "walk.mcap", topics=["/joint_states", "/heeltoe_sim/odom"]), run_dir)


@pytest.fixture(scope="module")
def reference_walk(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> tuple[Any, ...]:
    """The undisturbed one-host lockstep walk the others are compared with."""
    return _lockstep_walk(tmp_path_factory.mktemp("reference"), domain_id)


def _assert_identical(run1: tuple[Any, ...], run2: tuple[Any, ...]) -> None:
    """Same outcome, every physical metric equal, bit-identical /joint_states and odometry over the walk."""
    import numpy as np

    (p1, s1, b1, _), (p2, s2, b2, _) = run1, run2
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


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=30)


@pytest.fixture(scope="module")
def impaired_walk(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> tuple[tuple[Any, ...], dict | None, str]:
    """The reference walk again through a relay that drops, duplicates and delays single lockstep
    messages (RELAY_IMPAIRMENTS) -- and, where the machine can create network namespaces, across
    two of them: the sim in one, walk.py with the planner, the controller and the relay in the
    other, joined only by a veth pair (10.213.0.1/30 -- 10.213.0.2/30), DDS discovery over that
    link (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, UDP only: no shared memory). One walk for the two
    tests below (they were a walk each). Returns (the walk, the sim's veth counters or None, why
    the walk ran on one host: "" when it did not)."""
    import shutil

    out = tmp_path_factory.mktemp("impaired")
    relay = ("--lockstep-relay", RELAY_IMPAIRMENTS)
    tag = f"{os.getpid() % 100000}"
    ns_sim, ns_rest, veth_sim, veth_rest = f"htsim{tag}", f"htctl{tag}", f"hts{tag}", f"htc{tag}"
    if shutil.which("ip") is None:
        return _lockstep_walk(out, domain_id, *relay), None, "no 'ip' command (iproute2): cannot create network namespaces"
    try:
        _ip("netns", "add", ns_sim)
    except (subprocess.CalledProcessError, OSError) as err:
        why = f"cannot create network namespaces here (needs root / CAP_SYS_ADMIN): {getattr(err, 'stderr', err)}"
        return _lockstep_walk(out, domain_id, *relay), None, why
    try:
        _ip("netns", "add", ns_rest)
        _ip("link", "add", veth_sim, "type", "veth", "peer", "name", veth_rest)
        for ns, dev, addr in ((ns_sim, veth_sim, "10.213.0.1/30"), (ns_rest, veth_rest, "10.213.0.2/30")):
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", addr, "dev", dev)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)  # DDS discovery multicast over the link
        run = _lockstep_walk(
            out, domain_id, *relay, "--node-prefix", f"sim=ip netns exec {ns_sim}",
            prefix=("ip", "netns", "exec", ns_rest),
            env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"},
        )
        stats = subprocess.run(["ip", "-n", ns_sim, "-s", "-j", "link", "show", veth_sim],
                               check=True, capture_output=True, text=True).stdout
        link = json.loads(stats)[0]["stats64"]
    finally:
        for ns in (ns_sim, ns_rest):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)
    return run, link, ""


def test_two_lockstep_walks_are_identical(reference_walk: tuple[Any, ...], impaired_walk: tuple[Any, ...]) -> None:
    """Determinism: the same lockstep walk (with a push) twice gives bit-identical /joint_states and
    odometry over the walk, and every physical metric of summary.json equal (only the wall-clock
    ones, WALL_CLOCK_METRICS, may differ) -- the second one through a relay that drops, duplicates
    and delays single lockstep messages (RELAY_IMPAIRMENTS): the lockstep protocol repairs every
    one (the sim re-sends the tick, the controller answers a re-sent tick from its cache). (The
    second walk is also the two-namespace walk where the machine allows, see impaired_walk.)"""
    run, _, _ = impaired_walk
    relay_log = (run[3] / "logs" / "lockstep_relay.log").read_text()
    for item in RELAY_IMPAIRMENTS.split(","):  # every impairment was applied
        action, _, rest = item.partition(":")
        which, _, t = rest.partition("@")
        assert f"{action} {which} t = {float(t.split(':')[0]):.3f} s" in relay_log, (item, relay_log[-2000:])
    _assert_identical(reference_walk, run)


def test_walk_across_two_network_namespaces_matches_the_one_host_walk(
    reference_walk: tuple[Any, ...], impaired_walk: tuple[Any, ...]
) -> None:
    """Across machines: the sim in one network namespace, walk.py with the planner and the
    controller in another, joined only by a veth pair, DDS discovery over that link (see
    impaired_walk): the lockstep walk completes bit-identical to the one-host walk, and its traffic
    crossed the link (the relay's impairments on the way: the protocol repairs them across hosts too)."""
    run, link, one_host = impaired_walk
    if one_host:
        pytest.skip(one_host)
    assert link["rx"]["bytes"] > 1_000_000 and link["tx"]["bytes"] > 10_000_000, link  # commands in, observations out
    _assert_identical(reference_walk, run)


def test_another_gait_walks_too(reference_walk: tuple[Any, ...]) -> None:
    """A gait besides table 7.1 walks heel-toe too: all steps, no fall, within 5 cm of the planned end
    point, toe-off over 20°. One walk with every gait parameter changed at once (OTHER_GAIT: shorter,
    slower steps, twice the double support), the determinism reference walk (its 3 N s push aside):
    the suite's time goes into walks."""
    proc, s, _, _ = reference_walk
    assert proc.returncode == 0, s.get("reason")
    p = s["walks"]["heel_toe"]["parameters"]["planner"]
    assert {f"planner.{k}:={p[k]}" for k in ("step_length", "step_time", "double_support_ratio")} == set(OTHER_GAIT)
    m = s["metrics"]
    assert m["completed"] and m["steps_completed"] == STEPS
    assert m["final_position_error_m"] <= 0.05
    assert m["toe_off_max_deg"] > 20.0
