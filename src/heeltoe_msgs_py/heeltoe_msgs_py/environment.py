"""The environment of every process heeltoe (or its tests) starts: DDS stays on this machine.

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the user already chose a range;
* a ``ROS_DOMAIN_ID`` per run: :func:`reserve_domain_id` takes an id no other heeltoe run on
  this machine holds (an ``flock`` on ``/tmp/heeltoe-ros-domain-<id>.lock`` for as long as the
  process lives), so parallel test runs never see each other;
* a domain id chosen by hand (``HEELTOE_DOMAIN_ID``: walk.py, the bench) is *claimed* with a
  shared lock (:func:`claim_domain_id`) for as long as the process lives: a run's own children
  share its domain, and no other run reserves it meanwhile (a reservation needs the lock alone,
  then keeps it shared for its children).
"""

from __future__ import annotations

import fcntl
import os
import random
from collections.abc import Mapping, MutableMapping
from typing import IO

DISCOVERY_RANGE_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DOMAIN_VAR = "ROS_DOMAIN_ID"
# FastDDS port arithmetic allows domain ids 0..232; keep clear of 0 (the default every other
# ROS program on the machine uses) and of the top of the range.
DOMAIN_MIN, DOMAIN_MAX = 10, 200

_held_locks: dict[int, IO[str]] = {}


def reserve_domain_id(seed: int | None = None, lock_dir: str = "/tmp") -> int:
    """Hold and return a ROS domain id that no other live heeltoe process holds."""
    ids = list(range(DOMAIN_MIN, DOMAIN_MAX + 1))
    random.Random(seed if seed is not None else os.getpid()).shuffle(ids)
    for domain in ids:
        if domain in _held_locks:
            return domain
        path = os.path.join(lock_dir, f"heeltoe-ros-domain-{domain}.lock")
        fh = open(path, "a+")  # noqa: SIM115 - held open for the life of the process
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)  # nobody holds or claims it
        except OSError:
            fh.close()
            continue
        fcntl.flock(fh.fileno(), fcntl.LOCK_SH)  # kept shared: this run's children claim it too
        _held_locks[domain] = fh
        return domain
    raise RuntimeError(f"no free ROS domain id in [{DOMAIN_MIN}, {DOMAIN_MAX}]")


def claim_domain_id(domain: int, lock_dir: str = "/tmp") -> bool:
    """Mark a domain id chosen by hand as in use for the life of this process (a shared lock:
    :func:`reserve_domain_id` in another run skips it).  False if it could not be claimed at
    once (another run is reserving it this instant); the domain is used anyway."""
    domain = int(domain)
    if domain in _held_locks:
        return True
    fh = open(os.path.join(lock_dir, f"heeltoe-ros-domain-{domain}.lock"), "a+")  # noqa: SIM115 - held open
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        return False
    _held_locks[domain] = fh
    return True


def localhost_env(
    base: Mapping[str, str] | None = None, domain_id: int | None = None
) -> dict[str, str]:
    """A copy of ``base`` (default ``os.environ``) that keeps DDS on this machine.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set to ``LOCALHOST`` unless ``base`` has it;
    ``ROS_DOMAIN_ID`` is ``domain_id`` when given, else ``base``'s.
    """
    env = dict(os.environ if base is None else base)
    env.setdefault(DISCOVERY_RANGE_VAR, "LOCALHOST")
    if domain_id is not None:
        env[DOMAIN_VAR] = str(int(domain_id))
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def apply_localhost_env(environ: MutableMapping[str, str] | None = None, domain_id: int | None = None) -> int | None:
    """Apply :func:`localhost_env` to this process (before ``rclpy.init``). Returns the domain."""
    target = os.environ if environ is None else environ
    env = localhost_env(target, domain_id)
    target.update(env)
    dom = env.get(DOMAIN_VAR)
    return int(dom) if dom is not None else None
