"""Start heeltoe nodes as processes: used by ``walk.py`` and the tests (no rclpy here).

:class:`NodeProcess` / :class:`ProcessGroup`: ``subprocess`` with the localhost DDS environment
(:mod:`heeltoe_msgs_py.environment`), each node in its own process group, stopped with SIGINT ->
wait -> SIGTERM -> SIGKILL, so that no process outlives its owner.  Talking to the nodes over ROS
is :class:`heeltoe_walk.ros.probe.GraphProbe`'s job.
"""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from heeltoe_msgs_py.environment import localhost_env

_LIVE: set[NodeProcess] = set()
STACK_DUMP_WAIT_S = 1.0  # [s] wall: after SIGUSR1 (stacks to the log), before SIGKILL


def _kill_all_at_exit() -> None:
    for proc in list(_LIVE):
        proc.stop(timeout=1.0)


atexit.register(_kill_all_at_exit)


def find_executable(name: str) -> str:
    """Path of a heeltoe console script: next to this interpreter first, then on PATH."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f"executable '{name}' not found next to {sys.executable} or on PATH")
    return found


def ros_args(
    params: Mapping[str, Any] | None = None,
    params_files: Sequence[str | os.PathLike[str]] = (),
    remaps: Mapping[str, str] | None = None,
) -> list[str]:
    """``--ros-args`` list: ``--params-file F`` ..., ``-p name:=value`` ..., ``-r a:=b`` ..."""
    out = ["--ros-args"]
    for f in params_files:
        out += ["--params-file", str(f)]
    for k, v in (params or {}).items():
        if isinstance(v, bool):
            val = "true" if v else "false"
        else:
            val = str(v)
        out += ["-p", f"{k}:={val}"]
    for a, b in (remaps or {}).items():
        out += ["-r", f"{a}:={b}"]
    return out


@dataclass(eq=False)
class NodeProcess:
    """One node process.  ``log_dir`` receives ``<name>.log`` (stdout + stderr)."""

    name: str
    argv: list[str]
    env: dict[str, str]
    log_dir: Path
    popen: subprocess.Popen[bytes] | None = None
    log_path: Path = field(init=False)

    def __post_init__(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = self.log_dir / f"{self.name}.log"

    def start(self) -> NodeProcess:
        log = open(self.log_path, "ab")  # noqa: SIM115 - owned by the child
        self.popen = subprocess.Popen(  # noqa: S603 - our own executables
            self.argv,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        log.close()
        _LIVE.add(self)
        return self

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen else None

    def alive(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def returncode(self) -> int | None:
        return None if self.popen is None else self.popen.poll()

    def signal(self, sig: int) -> None:
        if self.alive():
            assert self.popen is not None
            try:
                os.kill(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def wait(self, timeout: float) -> int | None:
        if self.popen is None:
            return None
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout: float = 2.0, interrupted: bool = False) -> int | None:
        """SIGINT, wait ``timeout``; SIGTERM, wait; SIGKILL the whole process group.

        ``interrupted``: SIGINT was already sent (by :meth:`ProcessGroup.stop_all`); a second one
        could land after rclpy restored the default handler and kill the node with -2."""
        if self.popen is None:
            return None
        code = self.popen.poll()
        if code is None:
            for sig in (signal.SIGINT, signal.SIGTERM):
                if not (interrupted and sig == signal.SIGINT):
                    self.signal(sig)
                code = self.wait(timeout)
                if code is not None:
                    break
        if code is None:
            # the node would not stop: its stacks into its log first (base_node registers
            # faulthandler on SIGUSR1), so that the hang can be found, then SIGKILL
            self.signal(signal.SIGUSR1)
            code = self.wait(STACK_DUMP_WAIT_S)
        if code is None:
            try:
                os.killpg(self.popen.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            code = self.wait(5.0)
        else:
            # the node exited; make sure nothing it spawned survives
            try:
                os.killpg(self.popen.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        _LIVE.discard(self)
        return code

    def tail(self, n: int = 20) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""


class ProcessGroup:
    """Several node processes sharing one environment; ``stop_all`` stops every one."""

    def __init__(self, log_dir: str | os.PathLike[str], domain_id: int | None = None, env: Mapping[str, str] | None = None):
        self.log_dir = Path(log_dir)
        self.env = localhost_env(env, domain_id)
        self.procs: list[NodeProcess] = []

    def start(
        self,
        executable: str,
        name: str | None = None,
        params: Mapping[str, Any] | None = None,
        params_files: Sequence[str | os.PathLike[str]] = (),
        extra_args: Sequence[str] = (),
        prefix: Sequence[str] = (),
    ) -> NodeProcess:
        """Start ``executable`` (``prefix`` before it, e.g. ``ip netns exec NS``)."""
        argv = [*prefix, find_executable(executable), *ros_args(params, params_files), *extra_args]
        proc = NodeProcess(name or executable, argv, dict(self.env), self.log_dir).start()
        self.procs.append(proc)
        return proc

    def dead(self) -> list[NodeProcess]:
        return [p for p in self.procs if not p.alive()]

    def stop_all(self, timeout: float = 2.0) -> dict[str, int | None]:
        codes: dict[str, int | None] = {}
        # SIGINT all at once, then collect; escalate per process
        for p in self.procs:
            p.signal(signal.SIGINT)
        for p in self.procs:
            codes[p.name] = p.stop(timeout, interrupted=True)
        return codes

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()
