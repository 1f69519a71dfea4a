"""Start heeltoe nodes as processes and talk to them over ROS: used by ``walk.py`` and the tests.

* :class:`NodeProcess` / :class:`ProcessGroup`: ``subprocess`` with the localhost DDS
  environment (:mod:`heeltoe_msgs_py.environment`), each node in its own process group, stopped
  with SIGINT -> wait -> SIGTERM -> SIGKILL, so that no process outlives its owner.
* :class:`GraphProbe`: an rclpy node spun in a background thread that waits for publisher /
  subscriber counts (never a fixed sleep), collects messages with the contract's QoS, calls
  Trigger services, and gets/sets parameters remotely with ``AsyncParameterClient`` exactly as
  ``ros2 param set`` does.
"""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from std_srvs.srv import Trigger

from heeltoe_msgs_py.base_node import qos_profile
from heeltoe_msgs_py.contract import QosSpec, TopicSpec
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


class Collector:
    """Messages received on one topic (thread-safe list + condition)."""

    def __init__(self) -> None:
        self.messages: list[Any] = []
        self._cond = threading.Condition()

    def _cb(self, msg: Any) -> None:
        with self._cond:
            self.messages.append(msg)
            self._cond.notify_all()

    def wait_matched(self, n: int = 1, timeout: float = 15.0) -> None:
        """Block until this subscription has matched ``n`` publishers: a publisher in the graph
        (``wait_for_publishers``) may not have matched a new subscription yet, and a volatile
        message it sends before that never arrives here."""
        sub = getattr(self, "subscription", None)
        if sub is None:
            raise RuntimeError("Collector.wait_matched: not created by GraphProbe.collect")
        deadline = time.monotonic() + timeout
        while sub.get_publisher_count() < n:
            if time.monotonic() > deadline:
                raise TimeoutError(f"subscription on {sub.topic_name} matched {sub.get_publisher_count()} of {n} publishers")
            time.sleep(0.01)

    def wait_for(self, n: int = 1, timeout: float = 10.0, predicate: Callable[[Any], bool] | None = None) -> list[Any]:
        """Block until ``n`` messages (matching ``predicate``) arrived; return them."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                got = [m for m in self.messages if predicate is None or predicate(m)]
                if len(got) >= n:
                    return got
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"got {len(got)} of {n} messages within {timeout} s")
                self._cond.wait(left)

    def clear(self) -> None:
        with self._cond:
            self.messages.clear()

    @property
    def last(self) -> Any:
        with self._cond:
            return self.messages[-1] if self.messages else None


class GraphProbe:
    """A helper node spun in its own thread (call from the main thread)."""

    def __init__(self, name: str = "heeltoe_probe") -> None:
        if not rclpy.ok():
            rclpy.init()
            self._owns_context = True
        else:
            self._owns_context = False
        self.node = Node(name, parameter_overrides=[Parameter("use_sim_time", value=False)])

        self._entities: list[Any] = []  # publishers / subscriptions made through this probe
        self._closing = False
        self.spin_errors: list[str] = []  # exceptions raised by callbacks (the spin goes on)
        # A single-threaded executor (spun in slices by this thread): cheaper per message than
        # the 2-thread MultiThreadedExecutor this was -- the probe shares 2 cores with the three
        # nodes and fell seconds behind the 200 Hz streams of a lockstep walk on a slow machine.
        # (Not the EventsExecutor: subscriptions made after it started spinning got nothing --
        # the walk's recorder missed whole topics.)  HEELTOE_PROBE_EXECUTOR=multi: the old one.
        from rclpy.executors import Executor, MultiThreadedExecutor, SingleThreadedExecutor

        executor: Executor
        if os.environ.get("HEELTOE_PROBE_EXECUTOR", "single") == "multi":
            executor = MultiThreadedExecutor(num_threads=2)
        else:
            executor = SingleThreadedExecutor()
        self._executor = executor
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name="graph-probe", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        # One failing callback (or a race with an entity being destroyed) must not end the probe
        # for the rest of the session: spin in slices and keep going until close().
        while not self._closing and self.node.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception as err:  # noqa: BLE001
                self.spin_errors.append(repr(err))

    def close(self) -> None:
        self._closing = True
        self._thread.join(timeout=2.0)
        try:
            self._executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001
            pass
        self.node.destroy_node()
        if self._owns_context:
            rclpy.try_shutdown()

    # ---- graph ------------------------------------------------------------------------------
    def _wait(self, fn: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not fn():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
            time.sleep(0.01)

    def wait_for_publishers(self, topic: str, n: int = 1, timeout: float = 15.0) -> None:
        self._wait(lambda: self.node.count_publishers(topic) >= n, timeout, f"{n} publisher(s) on {topic}")

    def wait_for_subscribers(self, topic: str, n: int = 1, timeout: float = 15.0) -> None:
        self._wait(lambda: self.node.count_subscribers(topic) >= n, timeout, f"{n} subscriber(s) on {topic}")

    def wait_for_service(self, service: str, srv_type: Any = Trigger, timeout: float = 15.0) -> Any:
        client = self.node.create_client(srv_type, service)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {service} not available within {timeout} s")
        return client

    def wait_for_node(self, name: str, timeout: float = 15.0) -> None:
        self._wait(lambda: name in self.node.get_node_names(), timeout, f"node {name}")

    def wait_for_node_gone(self, name: str, timeout: float = 30.0) -> None:
        """Until no node called ``name`` is in the graph (a node of an earlier process stays there
        until DDS notices its participant is gone) -- so that a following :meth:`wait_for_node`
        sees the new process's node, not the old one's."""
        self._wait(lambda: name not in self.node.get_node_names(), timeout, f"node {name} gone from the graph")

    # ---- topics ----------------------------------------------------------------------------
    def collect(self, topic: str | TopicSpec, msg_type: Any, qos: QosSpec | QoSProfile | None = None) -> Collector:
        spec_name = topic.name if isinstance(topic, TopicSpec) else topic
        if qos is None:
            prof = qos_profile(topic) if isinstance(topic, TopicSpec) else QoSProfile(depth=10)
        elif isinstance(qos, QosSpec):
            prof = qos_profile(qos)
        else:
            prof = qos
        col = Collector()
        sub = self.node.create_subscription(msg_type, spec_name, col._cb, prof)
        col.subscription = sub  # type: ignore[attr-defined]  # keep it alive
        self._entities.append(sub)
        return col

    def publisher(self, topic: str | TopicSpec, msg_type: Any, qos: QosSpec | QoSProfile | None = None) -> Any:
        name = topic.name if isinstance(topic, TopicSpec) else topic
        if qos is None:
            prof = qos_profile(topic) if isinstance(topic, TopicSpec) else QoSProfile(depth=10)
        elif isinstance(qos, QosSpec):
            prof = qos_profile(qos)
        else:
            prof = qos
        pub = self.node.create_publisher(msg_type, name, prof)
        self._entities.append(pub)
        return pub

    def mark(self) -> int:
        """A marker for :meth:`release`: the number of entities made so far."""
        return len(self._entities)

    def release(self, since: int = 0) -> None:
        """Destroy the publishers and subscriptions made through :meth:`publisher` / :meth:`collect`
        after ``mark() == since`` (a latched publisher left alive would hand its message to later
        subscribers)."""
        for ent in self._entities[since:]:
            try:
                if hasattr(ent, "publish"):
                    self.node.destroy_publisher(ent)
                else:
                    self.node.destroy_subscription(ent)
            except Exception:  # noqa: BLE001 - already destroyed
                pass
        del self._entities[since:]

    # ---- services and parameters -----------------------------------------------------------
    def call_service(self, service: str, srv_type: Any = Trigger, request: Any = None,
                     timeout: float = 10.0, attempts: int = 3) -> Any:
        """Call ``service`` and return its response; a response that does not come within
        ``timeout`` is asked for again with a fresh client, at most ``attempts`` calls in all
        (then ``TimeoutError``).  For idempotent services only (``/heeltoe_sim/reset``: a second
        reset is one more fresh episode; ``/heeltoe_controller/start``): a lost request or a lost
        response (seen: "failed to send response (timeout)") costs one ``timeout``, not the run."""
        last: TimeoutError | None = None
        for _ in range(max(1, attempts)):
            client = self.wait_for_service(service, srv_type, timeout)
            try:
                fut = client.call_async(request if request is not None else srv_type.Request())
                self._wait(fut.done, timeout, f"response of {service}")
                return fut.result()
            except TimeoutError as err:
                last = err
            finally:
                self.node.destroy_client(client)
        assert last is not None
        raise TimeoutError(f"{last} ({attempts} attempts)")

    def call_trigger(self, service: str, timeout: float = 10.0, attempts: int = 3) -> Trigger.Response:
        """A std_srvs/Trigger call through :meth:`call_service` (retried while unanswered)."""
        return self.call_service(service, Trigger, None, timeout, attempts)

    def set_parameters(
        self, node_name: str, values: Mapping[str, Any], timeout: float = 10.0, atomic: bool = False
    ) -> list[SetParametersResult]:
        """Set parameters of a remote node (``ros2 param set``); returns one result per value.

        ``set_parameters`` sets the values one after another (the node sees, and may act on, each
        intermediate state: the planner replans after each); ``atomic=True`` uses
        ``set_parameters_atomically``: one change, one replan, all or nothing (then the single
        result is returned once per value)."""
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.node, node_name)
        if not client.wait_for_services(timeout_sec=timeout):
            raise TimeoutError(f"parameter services of {node_name} not available within {timeout} s")
        params = [Parameter(k, value=v) for k, v in values.items()]
        if atomic:
            fut = client.set_parameters_atomically(params)
            self._wait(fut.done, timeout, f"set_parameters_atomically on {node_name}")
            return [fut.result().result] * len(params)
        fut = client.set_parameters(params)
        self._wait(fut.done, timeout, f"set_parameters on {node_name}")
        return list(fut.result().results)

    def set_parameter_raw(self, node_name: str, msg: ParameterMsg, timeout: float = 10.0) -> SetParametersResult:
        """Set one parameter from a raw ``rcl_interfaces/Parameter`` (any type, e.g. a wrong one)."""
        from rcl_interfaces.srv import SetParameters

        client = self.node.create_client(SetParameters, f"{node_name}/set_parameters")
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"{node_name}/set_parameters not available")
        fut = client.call_async(SetParameters.Request(parameters=[msg]))
        self._wait(fut.done, timeout, f"set_parameters on {node_name}")
        self.node.destroy_client(client)
        return fut.result().results[0]

    def get_parameters(self, node_name: str, names: Iterable[str], timeout: float = 10.0) -> dict[str, Any]:
        from rclpy.parameter_client import AsyncParameterClient

        names = list(names)
        client = AsyncParameterClient(self.node, node_name)
        if not client.wait_for_services(timeout_sec=timeout):
            raise TimeoutError(f"parameter services of {node_name} not available within {timeout} s")
        fut = client.get_parameters(names)
        self._wait(fut.done, timeout, f"get_parameters on {node_name}")
        values = fut.result().values
        return {n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value for n, v in zip(names, values)}

    def all_parameters(self, node_name: str, timeout: float = 10.0) -> dict[str, Any]:
        """Every parameter of a remote node with its current value (``ros2 param dump``): the
        node's ``list_parameters`` then ``get_parameters`` services; names sorted."""
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.node, node_name)
        try:
            if not client.wait_for_services(timeout_sec=timeout):
                raise TimeoutError(f"parameter services of {node_name} not available within {timeout} s")
            fut = client.list_parameters()
            self._wait(fut.done, timeout, f"list_parameters on {node_name}")
            names = sorted(fut.result().result.names)
            fut = client.get_parameters(names)
            self._wait(fut.done, timeout, f"get_parameters on {node_name}")
            values = fut.result().values
        finally:
            from rclpy.client import Client

            for service_client in [v for v in vars(client).values() if isinstance(v, Client)]:
                self.node.destroy_client(service_client)
        return {n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value for n, v in zip(names, values)}
