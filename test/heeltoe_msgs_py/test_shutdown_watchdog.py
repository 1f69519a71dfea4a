"""run_node's shutdown watchdog: a teardown that hangs is ended with the node's exit code and
every thread's stack in the log (a child process that hangs after arming it)."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("rclpy")

CHILD = """
import threading, time
from heeltoe_msgs_py import base_node
base_node._exit_code["code"] = {code}
threading.Thread(target=time.sleep, args=(600,), name="stuck-join").start()  # non-daemon: exit would wait
base_node._arm_shutdown_watchdog("test_node", timeout=0.5)
time.sleep(600)  # a hung teardown
"""


@pytest.mark.parametrize("code", [0, 3])
def test_a_hung_teardown_is_ended_with_the_nodes_code_and_its_stacks(code: int) -> None:
    proc = subprocess.run([sys.executable, "-c", CHILD.format(code=code)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == code
    assert "[test_node] shutdown did not finish within 0.5 s" in proc.stderr
    assert "Thread 0x" in proc.stderr and "File " in proc.stderr  # faulthandler: every thread, its frames
