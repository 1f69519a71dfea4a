"""sim_node's realism parameters as a process (issue #16): an engine or sensor change is taken at
the next /heeltoe_sim/reset, never mid-episode (the sim's /diagnostics say which engine and which
sensors run); the nominal sensor profile corrupts the published ankle wrenches, not the ground
truth odometry."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped

from heeltoe_msgs_py.contract import NODE_SIM, SERVICE_RESET, TOPIC_DIAGNOSTICS, TOPIC_L_ANKLE_FT
from heeltoe_walk.processes import NodeProcess, ProcessGroup

pytest.importorskip("mujoco")

from test_sim_node import start_sim, wait_sim_up  # noqa: E402

from heeltoe_msgs_py.diagnostics import diag_values  # noqa: E402

pytestmark = pytest.mark.timeout(180)


@pytest.fixture(scope="module")
def sim(probe: Any, domain_id: int, tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeProcess]:
    group = ProcessGroup(tmp_path_factory.mktemp("sim_realism_logs"), domain_id=domain_id)
    try:
        proc = start_sim(group, "sim_realism", {"lockstep_timeout": 0.3})
        wait_sim_up(probe)
        yield proc
    finally:
        group.stop_all(timeout=2.0)


def _diag(probe: Any, pred: Any = lambda v: True) -> dict[str, str]:
    col = probe.collect(TOPIC_DIAGNOSTICS, DiagnosticArray)
    try:
        msgs = col.wait_for(1, 10.0, lambda m: (v := diag_values(m, NODE_SIM)) is not None and "physics_engine" in v and pred(v))
        v = diag_values(msgs[0])
        assert v is not None
        return v
    finally:
        probe.node.destroy_subscription(col.subscription)


def _fz_spread(probe: Any, n: int = 20) -> float:
    col = probe.collect(TOPIC_L_ANKLE_FT, WrenchStamped)
    try:
        msgs = col.wait_for(n, 20.0)[:n]
    finally:
        probe.node.destroy_subscription(col.subscription)
    fz = np.array([m.wrench.force.z for m in msgs])
    return float(np.std(np.diff(fz)))


def test_engine_and_sensor_changes_wait_for_the_reset(sim: NodeProcess, probe: Any) -> None:
    v = _diag(probe)
    assert (v["physics_engine"], v["sensors"]) == ("pybullet", "ideal"), v
    ideal_spread = _fz_spread(probe)
    results = probe.set_parameters(NODE_SIM, {"physics_engine": "mujoco", "sensor_profile": "nominal"})
    assert all(r.successful for r in results), [r.reason for r in results]
    # mid-episode: still the old engine and sensors
    v = _diag(probe, lambda v: True)
    assert (v["physics_engine"], v["sensors"]) == ("pybullet", "ideal"), v
    assert probe.call_trigger(SERVICE_RESET).success
    v = _diag(probe, lambda v: v["physics_engine"] == "mujoco")
    assert v["sensors"] == "modelled", v
    noisy_spread = _fz_spread(probe)
    # standing, the ideal F/T reading is smooth; with 0.5 N white noise per sample the
    # tick-to-tick differences spread by ~0.7 N
    assert noisy_spread > 0.3 > ideal_spread, (ideal_spread, noisy_spread)
    # and back (so the module leaves the default world behind)
    probe.set_parameters(NODE_SIM, {"physics_engine": "pybullet", "sensor_profile": "custom"})
    assert probe.call_trigger(SERVICE_RESET).success
    v = _diag(probe, lambda v: v["physics_engine"] == "pybullet")
    assert v["sensors"] == "ideal", v
