"""StopRequest (heeltoe_msgs_py.stop_signal): a stop signal sets a flag, interrupts a build, arms once.

Each case runs in a fresh interpreter: signal handlers belong to a process's main thread."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

PRELUDE = """
import os, signal, threading, time
from heeltoe_msgs_py.stop_signal import StopRequest
fired = []
stop = StopRequest(on_first_signal=fired.append).install()
"""


def run(body: str) -> str:
    code = PRELUDE + textwrap.dedent(body)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout.strip()


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_stop_signal_after_the_build_only_sets_the_flag(sig: str) -> None:
    out = run(f"""
        stop.building = False
        os.kill(os.getpid(), signal.{sig})
        for _ in range(100):  # the handler runs at the next bytecode; the watcher on its thread
            time.sleep(0.01)
        print(stop.requested, stop.signum == signal.{sig}, stop.count, fired == [signal.{sig}])
    """)
    assert out == "True True 1 True"


def test_a_stop_signal_during_the_build_interrupts_it() -> None:
    out = run("""
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(100):
                time.sleep(0.01)
            print("not interrupted")
        except KeyboardInterrupt:
            print("interrupted", stop.requested)
    """)
    assert out == "interrupted True"


def test_a_second_signal_is_counted_and_arms_nothing_more() -> None:
    out = run("""
        stop.building = False
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.2)
        print(stop.count, stop.signum == signal.SIGINT, len(fired))
    """)
    assert out == "2 True 1"


def test_the_watcher_arms_without_the_main_thread() -> None:
    """The C handler writes the signal number to the wakeup pipe; the watcher thread reads it and
    arms, whatever the main thread is doing (here the byte is written directly: no handler runs)."""
    out = run("""
        stop.building = False
        gate = threading.Event()
        stop._on_first_signal = lambda s: (fired.append(s), gate.set())
        os.write(stop._pipe[1], bytes([signal.SIGTERM]))
        print(gate.wait(10.0), fired == [signal.SIGTERM], stop.requested)
    """)
    assert out == "True True False"


def test_uninstall_restores_the_handlers() -> None:
    """Whatever was there before (the default handlers, or SIG_IGN inherited from a parent that
    ignores SIGINT, as a pytest-xdist worker's children do) is back after uninstall."""
    out = run("""
        stop.uninstall()
        before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
        again = StopRequest(on_first_signal=fired.append).install()
        installed = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
        again.uninstall()
        after = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
        print(after == before, installed != before, signal.set_wakeup_fd(-1))
    """)
    assert out == "True True -1"
