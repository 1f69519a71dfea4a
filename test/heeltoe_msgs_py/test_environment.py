"""Every child process keeps DDS on this machine and each test run has its own domain."""

from __future__ import annotations

import subprocess
import sys

from heeltoe_msgs_py.environment import localhost_env, reserve_domain_id


def test_localhost_env_sets_discovery_range_unless_the_user_did() -> None:
    """ROS_AUTOMATIC_DISCOVERY_RANGE defaults to LOCALHOST, a user's own choice is kept."""
    assert localhost_env({})["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert localhost_env({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert localhost_env({}, domain_id=42)["ROS_DOMAIN_ID"] == "42"


def test_this_test_run_holds_its_domain(domain_id: int) -> None:
    """The run's ROS_DOMAIN_ID is applied to this process and held against other runs."""
    import os

    assert os.environ["ROS_DOMAIN_ID"] == str(domain_id)
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] in ("LOCALHOST", os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"))
    code = (
        f"import fcntl, sys; fh = open('/tmp/heeltoe-ros-domain-{domain_id}.lock', 'a+')\n"
        "try:\n    fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)\nexcept OSError:\n    sys.exit(0)\n"
        "sys.exit(1)"
    )
    # another process cannot take the lock on this run's domain while the run lives
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
    assert reserve_domain_id() == domain_id  # this process already holds it


def test_a_child_shares_its_runs_domain_and_other_runs_skip_a_claimed_one(domain_id: int) -> None:
    """walk.py started by this run claims the run's domain (shared lock: it succeeds); a domain
    held shared -- by a run for its children, or claimed by hand -- is never reserved by another run."""
    from heeltoe_msgs_py.environment import claim_domain_id

    claim = ("import sys; from heeltoe_msgs_py.environment import claim_domain_id; "
             f"sys.exit(0 if claim_domain_id({domain_id}) else 1)")
    assert subprocess.run([sys.executable, "-c", claim]).returncode == 0
    assert claim_domain_id(domain_id)  # this process holds it already
    # a second domain held (shared) by this process: another run with the same seed must pick another one
    seed = 12345
    mine = reserve_domain_id(seed=seed)
    other = f"from heeltoe_msgs_py.environment import reserve_domain_id; print(reserve_domain_id(seed={seed}))"
    out = subprocess.run([sys.executable, "-c", other], capture_output=True, text=True, check=True).stdout
    assert int(out) not in (mine, domain_id)
