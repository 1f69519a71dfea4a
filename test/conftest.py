"""Shared pytest fixtures for heeltoe.

* The whole test run uses one ROS domain id that no other heeltoe run on this machine holds
  (:func:`heeltoe_msgs_py.environment.reserve_domain_id`) and keeps DDS on localhost; it is
  applied to this process before anything initialises rclpy, and to every child process.
* ``probe``: a :class:`~heeltoe_walk.ros.probe.GraphProbe` (a test node spun in a
  background thread): wait for publisher/subscriber counts, collect messages with the
  contract's QoS, call services, get/set parameters remotely as ``ros2 param set`` does.
* ``nodes``: a :class:`~heeltoe_walk.processes.ProcessGroup` to start node processes
  with parameters; every process is stopped at teardown, also when the test fails (and the
  tail of each node's log is printed on failure).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from heeltoe_msgs_py.environment import apply_localhost_env, reserve_domain_id

# All randomness is seeded: hypothesis draws the same examples on every run (and in CI).
settings.register_profile(
    "heeltoe", derandomize=True, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.load_profile("heeltoe")

ROOT = Path(__file__).resolve().parents[1]
DOMAIN_ID = reserve_domain_id()
apply_localhost_env(domain_id=DOMAIN_ID)
os.environ.setdefault("HEELTOE_ROBOT_CONFIG", str(ROOT / "config" / "robot.yaml"))


def pytest_report_header(config: pytest.Config) -> str:
    return f"heeltoe: ROS_DOMAIN_ID={DOMAIN_ID} ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}"


@pytest.fixture(scope="session")
def domain_id() -> int:
    return DOMAIN_ID


@pytest.fixture(scope="session")
def probe() -> Iterator[object]:
    from heeltoe_walk.ros.probe import GraphProbe

    p = GraphProbe("heeltoe_test_probe")
    try:
        yield p
    finally:
        p.close()


@pytest.fixture(autouse=True)
def _release_probe_entities(request: pytest.FixtureRequest) -> Iterator[None]:
    """After each test, the session probe drops the publishers/subscriptions the test made
    (those of wider-scoped fixtures, made before the test started, stay)."""
    probe = request.getfixturevalue("probe") if "probe" in request.fixturenames else None
    mark = probe.mark() if probe is not None else 0
    yield
    if probe is not None:
        probe.release(since=mark)


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


@pytest.fixture
def nodes(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[object]:
    from heeltoe_walk.processes import ProcessGroup

    group = ProcessGroup(tmp_path / "logs", domain_id=DOMAIN_ID)
    _wait_for_previous_nodes_to_leave(request)
    try:
        yield group
    finally:
        group.stop_all(timeout=2.0)
        failed = getattr(request.node, "rep_call", None)
        if failed is not None and failed.failed:
            for p in group.procs:
                print(f"----- {p.name} (exit {p.returncode()}) log tail -----\n{p.tail(40)}")


def _wait_for_previous_nodes_to_leave(request: pytest.FixtureRequest, timeout: float = 15.0) -> None:
    """Isolation: a node an earlier test stopped may still be in the graph for a moment (its
    /clock and observations would reach this test's nodes); wait until no heeltoe node is left."""
    import time

    probe = request.getfixturevalue("probe")
    names = ("heeltoe_sim", "heeltoe_planner", "heeltoe_controller")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = [n for n in probe.node.get_node_names() if n in names]
        if not alive and probe.node.count_publishers("/clock") == 0:
            return
        time.sleep(0.05)


@pytest.fixture(scope="session")
def robot():
    from heeltoe_model.robot import load_robot

    return load_robot(ROOT / "config" / "robot.yaml")


@pytest.fixture(scope="session")
def kin(robot):
    """The robot's kinematics (Pinocchio model of ``robot``); a module may define its own."""
    from heeltoe_model.kinematics import RobotKinematics

    return RobotKinematics(robot)


# `make test-fast` (HEELTOE_TEST_FAST=1): the edit loop runs every property-based test with a
# quarter of its examples (at least 10; still derandomized, so the same ones every run).
# `make test` runs them all.
FAST_EXAMPLES_SHARE = 0.25


# `make test` runs the files on three workers (pytest-xdist, ``--dist loadfile``: a file's
# module-scoped walks stay on one worker; a worker takes the next file of the queue when it is
# down to its last two tests). The files with the longest walks go first, so that no worker is
# left with a long file at the end while the others idle; the rest keep their order. The
# weights are a file's approximate seconds on the 2-core machine in one process (`--durations`,
# 2026-12-25; test_walk.py and test_realism_walk.py less the walk each gave up to a shared one,
# docs/results.md "The suite on two cores"); a file not listed weighs nothing.
FILE_WEIGHTS_S = {
    "test/integration/test_online_walk.py": 230,
    "test/integration/test_walk.py": 120,
    "test/integration/test_faults.py": 130,
    "test/integration/test_push_recovery.py": 65,
    "test/integration/test_malformed_messages.py": 45,
    "test/integration/test_realism_walk.py": 35,
    "test/integration/test_goal_walk.py": 30,
    "test/integration/test_splice_walk.py": 25,
    "test/integration/test_push_recovery_inprocess.py": 25,
    "test/integration/test_sim_node.py": 20,
    "test/heeltoe_msgs_py/test_layout.py": 16,
}


def _heavy_files_first(items: list[pytest.Item]) -> None:
    def weight(item: pytest.Item) -> int:
        path = Path(str(item.fspath)).resolve()
        rel = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else path.as_posix()
        return FILE_WEIGHTS_S.get(rel, 0)

    items.sort(key=lambda item: -weight(item))  # stable: a file's tests keep their order


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    _heavy_files_first(items)
    if os.environ.get("HEELTOE_TEST_FAST") != "1":
        return
    for item in items:
        test = getattr(item, "obj", None)
        own = getattr(test, "_hypothesis_internal_use_settings", None)  # a @given test's settings
        if own is None or getattr(test, "hypothesis", None) is None:
            continue
        n = max(10, int(own.max_examples * FAST_EXAMPLES_SHARE))
        if n < own.max_examples:
            test._hypothesis_internal_use_settings = settings(own, max_examples=n)  # type: ignore[union-attr]
