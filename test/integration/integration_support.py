"""Helpers shared by the integration tests (imported as a module: pytest puts this folder on sys.path).

* :func:`run_walk_py`: ``walk.py --no-record --quiet`` as a process on the test's domain, its
  summary's main walk (``walks.heel_toe``) with the process's output tail and exit code;
* :func:`planner_values`: the planner's ``/diagnostics`` key/values in one DiagnosticArray;
* :func:`planner_input`: what a test of one planner input topic needs -- the plan collector
  (after the first plan), a ``/diagnostics`` collector and a publisher matched to the planner.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from heeltoe_msgs_py.contract import TOPIC_DIAGNOSTICS, TOPIC_PLAN_COM, TopicSpec

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT = 30.0  # [s] wall-clock limit of one wait on the graph or a message


def run_walk_py(tmp: Path, domain_id: int, *args: str, timeout: float = 900.0, record: bool = False) -> dict[str, Any]:
    """Run ``walk.py --no-record --quiet --out tmp *args`` on ``domain_id`` (``record``: the bag and
    its metrics, ``--no-report``, instead of ``--no-record``); return the summary's
    ``walks.heel_toe`` entry plus ``_stdout`` (the output's last 4000 characters) and ``_code``."""
    env = dict(os.environ)
    env["HEELTOE_DOMAIN_ID"] = str(domain_id)
    cmd = [sys.executable, str(ROOT / "walk.py"), "--no-report" if record else "--no-record", "--quiet",
           "--out", str(tmp), *args]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    summary = json.loads(((tmp / "latest").resolve() / "summary.json").read_text())
    walk: dict[str, Any] = summary["walks"]["heel_toe"]
    walk["_stdout"] = proc.stdout[-2000:] + proc.stderr[-2000:]
    walk["_code"] = proc.returncode
    return walk


def planner_values(msg: Any) -> dict[str, str]:
    """The key/values of the planner's status in a DiagnosticArray ({} when it has none)."""
    st = next((s for s in msg.status if "heeltoe_planner" in s.name), None)
    return {kv.key: kv.value for kv in st.values} if st is not None else {}


def wait_matched(pub: Any, timeout: float = TIMEOUT) -> None:
    """Until ``pub`` has matched the planner's subscription (the graph may list it earlier)."""
    deadline = time.monotonic() + timeout
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            raise TimeoutError(f"{pub.topic_name}: no subscription matched within {timeout} s")
        time.sleep(0.01)


def planner_input(probe: Any, spec: TopicSpec, msg_type: type) -> tuple[Any, Any, Any]:
    """(plan trunk-path collector holding the first plan, /diagnostics collector, publisher on
    ``spec`` matched to the planner's subscription)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Path as PathMsg

    com = probe.collect(TOPIC_PLAN_COM, PathMsg)
    com.wait_for(1, TIMEOUT)
    diag = probe.collect(TOPIC_DIAGNOSTICS, DiagnosticArray)
    pub = probe.publisher(spec, msg_type)
    probe.wait_for_subscribers(spec.name, timeout=TIMEOUT)
    wait_matched(pub)
    return com, diag, pub
