"""The packages install so that ``ros2 run <pkg> <exe>`` finds them, in the venv and with colcon."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from heeltoe_msgs_py.contract import NODE_CONTROLLER, NODE_PLANNER, NODE_SIM
from heeltoe_msgs_py.environment import localhost_env

ROOT = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)
PACKAGES = ("heeltoe_model", "heeltoe_msgs_py", "heeltoe_planner", "heeltoe_controller", "heeltoe_sim", "heeltoe_walk")
EXECUTABLES = {
    "heeltoe_planner": ("planner_node", NODE_PLANNER),
    "heeltoe_controller": ("controller_node", NODE_CONTROLLER),
    "heeltoe_sim": ("sim_node", NODE_SIM),
}

# What ros2run does (ros2run/api/__init__.py: get_executable_path): the package prefix from the
# ament index, then <prefix>/lib/<package>/<executable>, which must be an executable file.
LOOKUP = r"""
import json, os, sys
from ament_index_python.packages import get_package_prefix, get_package_share_directory
out = {}
for pkg, exe in json.loads(sys.argv[1]).items():
    prefix = get_package_prefix(pkg)
    path = os.path.join(prefix, 'lib', pkg, exe) if exe else None
    out[pkg] = {'prefix': prefix, 'share': get_package_share_directory(pkg), 'exe': path,
                'exe_ok': bool(path) and os.path.isfile(path) and os.access(path, os.X_OK)}
print(json.dumps(out))
"""


def _lookup(*prefixes: Path) -> dict:
    import json

    env = localhost_env()
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(str(p) for p in prefixes)
    wanted = {p: EXECUTABLES.get(p, (None,))[0] for p in PACKAGES}
    out = subprocess.run(
        [sys.executable, "-c", LOOKUP, json.dumps(wanted)], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout)


def test_ament_index_resolves_every_package_in_the_venv() -> None:
    """With AMENT_PREFIX_PATH=<venv>, every package and executable resolves as ros2 run looks it up."""
    found = _lookup(VENV)
    for pkg in PACKAGES:
        assert Path(found[pkg]["prefix"]).resolve() == VENV.resolve(), found[pkg]
        assert (Path(found[pkg]["share"]) / "package.xml").is_file()
        assert (Path(found[pkg]["share"]) / "config" / "robot.yaml").is_file()
    for pkg, (exe, _) in EXECUTABLES.items():
        assert found[pkg]["exe_ok"], f"{pkg}: {found[pkg]['exe']} is not an executable file"
        on_path = VENV / "bin" / exe
        assert on_path.is_file() and os.access(on_path, os.X_OK), f"{on_path} (the venv console script) is missing"


READY_LINE = {"heeltoe_planner": "planning WalkParams", "heeltoe_controller": "controller ready",
              "heeltoe_sim": "sim ready"}  # each node's last constructor log line


STALE_NODE_WAIT_S = 5.0  # [s] wall: how long a stale same-name node may take to leave the graph


@pytest.mark.parametrize("pkg", sorted(EXECUTABLES))
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_ros2_run_path_starts_the_node_and_it_stops_cleanly(pkg: str, sig: int, probe, domain_id: int, tmp_path: Path) -> None:
    """<prefix>/lib/<pkg>/<exe> starts a node with the contract's name; SIGINT/SIGTERM stop it with exit 0
    before walk.py would escalate (NODE_STOP_TIMEOUT_S = 5 s; the bound is 4 s: the node's own teardown
    takes ~0.2 s, the interpreter's exit 1.5-2.5 s on a machine at load 20)."""
    exe, node_name = EXECUTABLES[pkg]
    path = _lookup(VENV)[pkg]["exe"]
    env = localhost_env(domain_id=domain_id)
    # an earlier test's node of the same name may still be in the graph (make test runs this file
    # after the walks on its worker): seen there, the signal went to a process that had not even
    # installed its handlers (exit -2 / -15, an empty log)
    try:
        probe.wait_for_node_gone(node_name, timeout=STALE_NODE_WAIT_S)
    except TimeoutError:
        # seen (fresh-clone runs, stops 24 and 25): a node of that name stayed in this worker's
        # graph view for > 30 s after its process ended; the readiness line below tells the new
        # process apart, so waiting longer only costs time
        pass
    log = open(tmp_path / f"{exe}.log", "wb")
    proc = subprocess.Popen(
        [path, "--ros-args", "-p", "use_sim_time:=false"], env=env, stdout=log, stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        probe.wait_for_node(node_name, timeout=30.0)
        # this process's own line, logged at the end of its node's constructor (its stop handlers
        # are installed before rclpy.init): the signal then reaches a node that is up
        deadline = time.monotonic() + 60.0
        while READY_LINE[pkg] not in (tmp_path / f"{exe}.log").read_text(errors="replace"):
            assert proc.poll() is None, (tmp_path / f"{exe}.log").read_text()
            assert time.monotonic() < deadline, f"{exe} logged no '{READY_LINE[pkg]}' in 60 s"
            time.sleep(0.1)
        t0 = time.monotonic()
        proc.send_signal(sig)
        code = proc.wait(timeout=10.0)
        elapsed = time.monotonic() - t0
        assert code == 0, (tmp_path / f"{exe}.log").read_text()
        assert elapsed < 4.0, f"{exe} took {elapsed:.2f} s to stop"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()


def test_colcon_build_gives_the_same_layout(tmp_path: Path) -> None:
    """colcon build of src/ installs marker, package.xml, config and lib/<pkg>/<exe> for every package."""
    colcon = shutil.which("colcon", path=str(VENV / "bin"))
    assert colcon, "colcon is a test dependency (requirements-dev.txt)"
    env = localhost_env()
    env.pop("AMENT_PREFIX_PATH", None)
    res = subprocess.run(
        [colcon, "--log-base", str(tmp_path / "log"), "build", "--base-paths", str(ROOT / "src"),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert f"{len(PACKAGES)} packages finished" in res.stdout, res.stdout[-2000:]
    for pkg in PACKAGES:
        prefix = tmp_path / "install" / pkg
        assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file()
        assert (prefix / "share" / pkg / "package.xml").is_file()
        assert (prefix / "share" / pkg / "config" / "robot.yaml").is_file()
    # as `source install/setup.bash` would: every package prefix on AMENT_PREFIX_PATH
    found = _lookup(*(tmp_path / "install" / p for p in PACKAGES))
    for pkg, (_exe, _) in EXECUTABLES.items():
        assert Path(found[pkg]["prefix"]) == tmp_path / "install" / pkg
        assert found[pkg]["exe_ok"], found[pkg]
    # colcon must not leave build products in the source tree
    assert not list((ROOT / "src").glob("*/build")), "colcon wrote into src/"


def test_package_xml_declares_real_dependencies() -> None:
    """Each package.xml is format 3, ament_python, and depends on rclpy (nodes) and the message packages it imports;
    the ROS-free model layer (heeltoe_model) does not depend on rclpy."""
    import re
    import xml.etree.ElementTree as ET

    for pkg in PACKAGES:
        root = ET.parse(ROOT / "src" / pkg / "package.xml").getroot()
        assert root.get("format") == "3"
        assert root.findtext("export/build_type") == "ament_python"
        deps = {e.text for e in root if e.tag in ("depend", "exec_depend")}
        assert ("rclpy" in deps) == (pkg != "heeltoe_model"), f"{pkg}: rclpy dependency"
        assert root.findtext("license")
        assert root.find("maintainer") is not None
        imported: set[str] = set()
        for f in (ROOT / "src" / pkg / pkg).glob("*.py"):
            pattern = r"^\s*(?:from|import) (\w+_msgs|std_srvs|rcl_interfaces|builtin_interfaces|rosgraph_msgs)\b"
            imported |= set(re.findall(pattern, f.read_text(), re.M))
        missing = imported - deps
        assert not missing, f"{pkg} imports {missing} without declaring them in package.xml"
