"""Talk to the heeltoe nodes over ROS: used by ``walk.py`` and the tests.

:class:`GraphProbe`: an rclpy node spun in a background thread that waits for publisher /
subscriber counts (never a fixed sleep), collects messages with the contract's QoS
(:class:`~heeltoe_walk.ros.collector.Collector`), calls Trigger services, and gets/sets
parameters remotely with ``AsyncParameterClient`` exactly as ``ros2 param set`` does.  Starting
the node processes is :mod:`heeltoe_walk.processes`'s job.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable, Mapping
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
from heeltoe_msgs_py.lean_loop import LeanSubscription
from heeltoe_walk.ros.collector import Collector
from heeltoe_walk.ros.tap import Tap


def _name_and_profile(topic: str | TopicSpec, qos: QosSpec | QoSProfile | None) -> tuple[str, QoSProfile]:
    """The topic name and the QoS of an endpoint on ``topic``: ``qos`` if given (a contract
    :class:`QosSpec` converted), else the contract's for a :class:`TopicSpec`, else depth 10."""
    name = topic.name if isinstance(topic, TopicSpec) else topic
    if qos is None:
        return name, qos_profile(topic) if isinstance(topic, TopicSpec) else QoSProfile(depth=10)
    if isinstance(qos, QosSpec):
        return name, qos_profile(qos)
    return name, qos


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
        # A single-threaded executor spun in slices (HEELTOE_PROBE_EXECUTOR=multi: the 2-thread one
        # it was); the EventsExecutor missed subscriptions made after it started spinning, and
        # takes no raw ones.  The tick-rate topics go to a Tap (latest(); the recorder's own).
        from rclpy.executors import Executor, MultiThreadedExecutor, SingleThreadedExecutor

        executor: Executor
        if os.environ.get("HEELTOE_PROBE_EXECUTOR", "single") == "multi":
            executor = MultiThreadedExecutor(num_threads=2)
        else:
            executor = SingleThreadedExecutor()
        self._executor = executor
        self._tap: Tap | None = None  # the high-rate readers of latest() (made on first use)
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
        if self._tap is not None:
            self._tap.close()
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
        spec_name, prof = _name_and_profile(topic, qos)
        col = Collector()
        sub = self.node.create_subscription(msg_type, spec_name, col._cb, prof)
        col.subscription = sub  # type: ignore[attr-defined]  # keep it alive
        self._entities.append(sub)
        return col

    def latest(self, topic: str | TopicSpec, msg_type: Any, qos: QosSpec | QoSProfile | None = None) -> Collector:
        """:meth:`collect` for a high-rate topic of which only the newest 2 messages are kept, read
        by the probe's :class:`~heeltoe_walk.ros.tap.Tap` (a fraction of the executor's CPU per message)."""
        if self._tap is None:
            self._tap = Tap(f"{self.node.get_name()}_tap", context=self.node.context)
        name, prof = _name_and_profile(topic, qos)
        col = Collector(keep=2)
        col.subscription = self._tap.subscribe(name, msg_type, prof, lambda m, _info: col._cb(m))  # type: ignore[attr-defined]
        return col

    def drop(self, col: Collector) -> None:
        """Destroy the subscription of a collector made by :meth:`collect` or :meth:`latest`."""
        sub = col.subscription  # type: ignore[attr-defined]
        if self._tap is not None and isinstance(sub, LeanSubscription):
            self._tap.unsubscribe(sub)
        else:
            self.node.destroy_subscription(sub)

    def publisher(self, topic: str | TopicSpec, msg_type: Any, qos: QosSpec | QoSProfile | None = None) -> Any:
        name, prof = _name_and_profile(topic, qos)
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
