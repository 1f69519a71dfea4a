"""What every heeltoe node shares on the ROS side: QoS profiles, the process life cycle,
parameter descriptors and diagnostics.

The life cycle (:func:`run_node`) is written once: init rclpy with the process' arguments
(``--ros-args`` included), build the node, spin it with the events executor until SIGINT or
SIGTERM, destroy it and exit 0.  A node given an override of a parameter it does not declare
(:func:`check_parameter_overrides`) logs why and exits 2 before it does anything.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Sequence
from typing import Any, Protocol

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.signals import SignalHandlerOptions

from heeltoe_msgs_py.contract import QosSpec, TopicSpec
from heeltoe_msgs_py.environment import apply_localhost_env
from heeltoe_msgs_py.parameter_names import (
    STRICT_PARAMETERS,
    STRICT_PARAMETERS_DEFAULT,
    declared_defaults,
    declared_names,
    unknown_parameter_reason,
)

# Local history kept for the reliable, volatile ("state") topics, by writers and readers.  The
# contract's depth 10 is what a peer may assume; the depth is not a requested/offered policy, so a
# deeper local history changes no matching.  It matters for reliable KEEP_LAST writers: a writer
# that publishes faster than a reader acknowledges (walk.py's recorder on a loaded machine, while
# the lockstep runs as fast as the machine allows) drops its oldest unacknowledged samples once its
# history is full, and the reader never sees them.  1000 samples are 5 s of 200 Hz ticks.
STATE_HISTORY_DEPTH = 1000


def qos_profile(spec: QosSpec | TopicSpec) -> QoSProfile:
    """The rclpy profile of a contract QoS (or of a topic's QoS); reliable volatile topics keep
    :data:`STATE_HISTORY_DEPTH` samples locally (see there)."""
    q = spec.qos if isinstance(spec, TopicSpec) else spec
    depth = max(q.depth, STATE_HISTORY_DEPTH) if q.reliable and not q.transient_local else q.depth
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if q.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if q.transient_local else DurabilityPolicy.VOLATILE,
    )


def float_descriptor(
    description: str, lo: float, hi: float, *, read_only: bool = False, step: float = 0.0
) -> ParameterDescriptor:
    """Descriptor of a double parameter constrained to ``[lo, hi]``."""
    return ParameterDescriptor(
        description=description,
        type=ParameterType.PARAMETER_DOUBLE,
        read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=float(lo), to_value=float(hi), step=step)],
    )


def int_descriptor(description: str, lo: int, hi: int, *, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description,
        type=ParameterType.PARAMETER_INTEGER,
        read_only=read_only,
        integer_range=[IntegerRange(from_value=int(lo), to_value=int(hi), step=1)],
    )


def bool_descriptor(description: str, *, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, type=ParameterType.PARAMETER_BOOL, read_only=read_only)


def string_descriptor(
    description: str, *, read_only: bool = False, choices: Sequence[str] | None = None
) -> ParameterDescriptor:
    extra = f" (one of: {', '.join(choices)})" if choices else ""
    return ParameterDescriptor(
        description=description + extra,
        type=ParameterType.PARAMETER_STRING,
        read_only=read_only,
        additional_constraints=extra.strip(),
    )


class ParameterSpecLike(Protocol):
    """A parameter declaration (the nodes' ``ParameterSpec``): its type is its default's."""

    @property
    def name(self) -> str: ...
    @property
    def default(self) -> Any: ...
    @property
    def description(self) -> str: ...
    @property
    def lo(self) -> float: ...
    @property
    def hi(self) -> float: ...
    @property
    def read_only(self) -> bool: ...
    @property
    def choices(self) -> tuple[str, ...] | None: ...


def spec_descriptor(p: ParameterSpecLike) -> ParameterDescriptor:
    """The descriptor of ``p`` by its default's type: bool, str (``choices``), int or float (``[lo, hi]``)."""
    if isinstance(p.default, bool):
        return bool_descriptor(p.description, read_only=p.read_only)
    if isinstance(p.default, str):
        return string_descriptor(p.description, read_only=p.read_only, choices=p.choices)
    if isinstance(p.default, int):
        return int_descriptor(p.description, int(p.lo), int(p.hi), read_only=p.read_only)
    return float_descriptor(p.description, p.lo, p.hi, read_only=p.read_only)


def declare_specs(node: Any, specs: Iterable[ParameterSpecLike]) -> None:
    """Declare every parameter of ``specs`` on ``node`` (a node or a declaration recorder), in order."""
    for p in specs:
        node.declare_parameter(p.name, p.default, spec_descriptor(p))


def publish(node: Node, publisher: Any, msg: Any) -> None:
    """``publisher.publish(msg)`` unless the process is shutting down (SIGINT races the executor)."""
    try:
        publisher.publish(msg)
    except Exception as err:  # noqa: BLE001 - only tolerated once the context is gone
        # CI (stop 23): "publisher's context is invalid" while context.ok() still said True
        # (the signal handler was shutting the context down at that moment)
        if node.context.ok() and "context is invalid" not in str(err):
            raise


_TYPE_NAMES = {
    ParameterType.PARAMETER_BOOL: "bool",
    ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "bool array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double array",
    ParameterType.PARAMETER_STRING_ARRAY: "string array",
    ParameterType.PARAMETER_NOT_SET: "not set",
}


def enforce_parameter_types(node: Node) -> None:
    """Refuse a wrong-typed parameter value with a reason that names the parameter.

    rclpy's own check ("Wrong parameter type, expected 'Type.DOUBLE' got 'Type.STRING'") runs
    before any on-set callback and names neither the parameter nor the value.  Call this after
    every parameter is declared and after the node's own on-set callback is added: it records
    each declared parameter's type, lets rclpy pass any type (``dynamic_typing``), and adds an
    on-set callback -- run first -- that refuses a value of another type (an integer for a double
    too, as ROS 2 does: write ``100.0``), restoring the descriptor's type that rclpy's dynamic
    typing overwrote.  An undeclare (a NOT_SET value) is refused the same way."""
    descriptors = node._descriptors  # noqa: SLF001 - rclpy keeps them here; no public setter
    kinds: dict[str, int] = {}
    for name, desc in descriptors.items():
        if desc.dynamic_typing:
            continue  # declared dynamic on purpose
        kinds[name] = int(desc.type)
        desc.dynamic_typing = True

    def check(params: list) -> object:
        from rcl_interfaces.msg import SetParametersResult

        for prm in params:
            want = kinds.get(prm.name)
            if want is None:
                continue
            got = int(prm.type_.value)
            if got != want:
                descriptors[prm.name].type = want  # dynamic typing set it to the refused value's
                return SetParametersResult(
                    successful=False,
                    reason=(
                        f"{prm.name} = {prm.value!r} has the wrong type ({_TYPE_NAMES.get(got, got)}): "
                        f"{prm.name} must be a {_TYPE_NAMES.get(want, want)}"
                        + (
                            f" (write {float(prm.value)!r})"
                            if want == ParameterType.PARAMETER_DOUBLE and got == ParameterType.PARAMETER_INTEGER
                            else ""
                        )
                    ),
                )
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(check)  # inserted first: runs before the node's own


class ParameterOverrideError(ValueError):
    """A parameter override the node refuses at start-up (an undeclared name); the message is
    the one-line reason.  :func:`run_node` exits with code 2 on it, without a traceback."""


def check_parameter_overrides(node: Node) -> None:
    """Refuse the overrides (``-p name:=value``, ``--params-file`` keys for this node) of names
    the node does not declare: log an error naming the closest declared names and raise
    :class:`ParameterOverrideError`, or -- with ``strict_parameters`` false (for one parameter
    file shared by several nodes) -- log a warning and go on.

    Call it once every parameter is declared and before the node starts anything (threads,
    plans, physics); :func:`run_node` calls it again after the node is built, for names declared
    later.  Declares ``strict_parameters`` (bool, default true, read-only) if the node did not."""
    if not node.has_parameter(STRICT_PARAMETERS):
        override = node._parameter_overrides.get(STRICT_PARAMETERS)  # noqa: SLF001 - rclpy keeps them here
        if override is not None and not isinstance(override.value, bool):
            text = f"{STRICT_PARAMETERS} = {override.value!r} must be a bool (true or false)"
            node.get_logger().error(text)
            raise ParameterOverrideError(text)
        node.declare_parameter(
            STRICT_PARAMETERS, STRICT_PARAMETERS_DEFAULT, bool_descriptor(
                "true: a parameter override (-p, --params-file) of a name this node does not declare is an "
                "error at start-up (the node exits 2); false: a warning", read_only=True))
    overrides = node._parameter_overrides  # noqa: SLF001 - the node's overrides: command line and files
    declared = set(node._parameters)  # noqa: SLF001 - every declared name (rclpy's own included)
    unknown = sorted(name for name in overrides if name not in declared)
    warned: set[str] = node.__dict__.setdefault("_heeltoe_unknown_warned", set())
    unknown = [name for name in unknown if name not in warned]
    if not unknown:
        return
    text = "; ".join(unknown_parameter_reason(node.get_name(), name, declared) for name in unknown)
    if node.get_parameter(STRICT_PARAMETERS).value:
        node.get_logger().error(f"{text} (refused; {STRICT_PARAMETERS}:=false only warns)")
        raise ParameterOverrideError(text)
    warned.update(unknown)
    node.get_logger().warning(f"{text} (ignored: {STRICT_PARAMETERS} is false)")


def make_diagnostics(
    node: Node, level: int, message: str, values: dict[str, object], name: str | None = None
) -> DiagnosticArray:
    """A one-status DiagnosticArray for ``node`` (``level``: DiagnosticStatus.OK/WARN/ERROR)."""
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    st = DiagnosticStatus()
    st.level = bytes([level]) if isinstance(level, int) else level
    st.name = name or node.get_fully_qualified_name()
    st.hardware_id = "heeltoe"
    st.message = message
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    arr.status = [st]
    return arr


DIAG_OK = DiagnosticStatus.OK
DIAG_WARN = DiagnosticStatus.WARN
DIAG_ERROR = DiagnosticStatus.ERROR


MAX_EXECUTOR_GLITCHES = 100  # consecutive spin errors after which run_node gives up (exit 1)
SHUTDOWN_WATCHDOG_S = 4.0  # [s] wall from the first stop signal: a stop that takes longer is forced (stacks
# logged first); below the harness' 5 s before it escalates to SIGTERM
SHUTDOWN_WATCHDOG_MARK = "shutdown did not finish within"  # the watchdog's line in the node's log
_watchdog_armed: list[str] = []  # the node name once the shutdown watchdog is armed
_watchdog_lock = threading.Lock()
_exit_code = {"code": 0}  # what the shutdown watchdog exits with (run_node's code once known)


STACK_DUMP_SIGNAL = signal.SIGUSR1  # every thread's Python stack to stderr (the node's log)


def _register_stack_dump() -> None:
    """SIGUSR1 writes every thread's stack to stderr from the C signal handler (faulthandler: no
    GIL needed, so it works in a process deadlocked inside rclpy / the DDS library).  The
    harness sends it before a SIGKILL: a node that would not stop leaves its stacks in its log
    (CI, stop 23: the planner ignored SIGINT and SIGTERM for 10 s after a complete walk)."""
    import faulthandler

    try:
        faulthandler.register(STACK_DUMP_SIGNAL, file=sys.stderr, all_threads=True, chain=False)
    except (AttributeError, ValueError, OSError, RuntimeError):  # no usable stderr / not POSIX
        pass


def _arm_shutdown_watchdog(name: str, timeout: float = SHUTDOWN_WATCHDOG_S) -> None:
    """Once the node is told to stop: if the process still runs ``timeout`` s later (seen once in
    a fresh-clone make test: the sim, killed with -9 by walk.py after SIGINT and SIGTERM, 5 s each,
    with nothing in its log), write every thread's stack to stderr (the node's log) and exit with
    the node's code.  The teardown (executor shutdown, DDS entities, a thread join, interpreter
    exit) is then never what decides a walk's outcome; the stacks say where it hung.  That timer
    is Python and needs the GIL; a thread that deadlocks holding it is caught by faulthandler's
    own C thread half a second later (stacks, then exit code 1)."""
    import faulthandler

    def fire() -> None:
        try:
            sys.stderr.write(f"[{name}] {SHUTDOWN_WATCHDOG_MARK} {timeout} s: thread stacks follow, "
                             f"then a forced exit with code {_exit_code['code']}\n")
            faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
            sys.stderr.flush()
            sys.stdout.flush()
        finally:
            os._exit(_exit_code["code"])

    with _watchdog_lock:
        if _watchdog_armed:
            return  # once: the first stop signal (watcher thread) or the end of the spin loop
        _watchdog_armed.append(name)
    timer = threading.Timer(timeout, fire)
    timer.daemon = True
    timer.start()
    try:
        faulthandler.dump_traceback_later(timeout + 0.5, repeat=False, file=sys.stderr, exit=True)
    except (ValueError, OSError, RuntimeError):  # no usable stderr
        pass


def run_node(
    factory: Callable[[], Node],
    args: Sequence[str] | None = None,
    *,
    executor: str = "events",
    on_shutdown: Iterable[Callable[[], None]] = (),
) -> int:
    """Run one node until SIGINT/SIGTERM; return the process exit code (0 on a clean stop).

    The stop signals only set a flag (:class:`heeltoe_msgs_py.stop_signal.StopRequest`; rclpy's
    own handlers are not installed): the main thread spins in bounded slices, sees the flag
    between two of them, and then shuts the executor, the node and the context down itself --
    never under a running callback.  A signal while the node is still being built interrupts the
    build (``KeyboardInterrupt``), which is a requested stop (code 0).  The first signal also arms
    the shutdown watchdog (stacks to the log, then an exit with the node's code) from a watcher
    thread, so that a teardown that hangs never decides a walk's outcome.
    """
    from heeltoe_msgs_py.stop_signal import StopRequest

    apply_localhost_env()
    _register_stack_dump()
    name = {"node": "heeltoe node"}
    stop = StopRequest(on_first_signal=lambda _sig: _arm_shutdown_watchdog(name["node"])).install()
    node: Node | None = None
    code = 0
    try:
        rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
        node = factory()
        name["node"] = node.get_name()
        check_parameter_overrides(node)  # again: the names the node declared after its own check
        ex = _make_executor(executor)
        ex.add_node(node)
        stop.building = False
        if stop.requested:
            raise KeyboardInterrupt  # the signal came between the build and the flag
        try:
            # bounded slices: the flag is read between two of them (the events executor's
            # blocking spin() would never return)
            context = node.context
            glitches = 0  # consecutive executor errors
            while not stop.requested and context.ok():
                try:
                    ex.spin_once(timeout_sec=0.05)
                    glitches = 0
                except RuntimeError as err:
                    # Seen at a stop while rclpy's handlers shut the context down under the
                    # executor ("Unable to convert call argument '0' to Python object"); kept
                    # as a guard: one bad event is logged and skipped, an executor that keeps
                    # failing is fatal.
                    if stop.requested or not context.ok():
                        break
                    glitches += 1
                    if glitches > MAX_EXECUTOR_GLITCHES:
                        raise
                    node.get_logger().warning(f"executor error, event skipped: {err}", throttle_duration_sec=1.0)
        finally:
            _trace("loop ended")
            # a second signal during the teardown is only counted; the watchdog ends a hang
            _arm_shutdown_watchdog(node.get_name())
            ex.shutdown(timeout_sec=0.5)
            _trace("executor shut down")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterOverrideError:
        code = 2  # logged by check_parameter_overrides, one line
    except Exception as err:  # noqa: BLE001 - report and exit non-zero, never a traceback loop
        if stop.requested or not rclpy.ok():
            # a stop signal arrived while the node was still being built
            return _finish(node, on_shutdown, 0)
        print(f"[{getattr(node, 'get_name', lambda: '?')()}] fatal: {err!r}", file=sys.stderr)
        import traceback

        traceback.print_exc()
        code = 1
    return _finish(node, on_shutdown, code)


def _trace(what: str) -> None:
    if os.environ.get("HEELTOE_STOP_TRACE"):
        import time

        print(f"STOP_TRACE {time.monotonic():.3f} {what}", file=sys.stderr, flush=True)


def _make_executor(kind: str) -> Any:
    """The executor ``run_node`` spins: ``events`` (rclpy's EventsExecutor), ``multi`` or single."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind == "multi":
        from rclpy.executors import MultiThreadedExecutor

        return MultiThreadedExecutor(num_threads=2)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def _finish(node: Node | None, on_shutdown: Iterable[Callable[[], None]], code: int) -> int:
    _exit_code["code"] = code  # the shutdown watchdog's code if the teardown below hangs
    for fn in on_shutdown:
        try:
            fn()
        except Exception:  # noqa: BLE001
            pass
    if node is not None:
        try:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            _trace("node closed")
            node.destroy_node()
            _trace("node destroyed")
        except Exception:  # noqa: BLE001
            pass
    try:
        rclpy.try_shutdown()
    except Exception:  # noqa: BLE001 - the signal handler shut the context down at the same moment
        pass
    _trace("context shut down")
    return code


def main_wrapper(factory: Callable[[], Node]) -> None:
    """Console-script entry: run ``factory``'s node and exit with its code."""
    code = run_node(factory)
    _trace("exiting")
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code) if os.environ.get("HEELTOE_FAST_EXIT") else sys.exit(code)


class NodeEntry:
    """A node module's entry points for its node class: ``main`` (the console script: run the
    node, exit with its code) and ``parameter_names`` (every parameter name the node has: its
    declarations -- ``node_class._declare_parameters`` run on a recorder -- rclpy's and heeltoe's)."""

    def __init__(self, node_class: type[Node], *, unbuffered: bool = False) -> None:
        self.node_class = node_class
        self.unbuffered = unbuffered  # PYTHONUNBUFFERED=1 for the node's children (default: unchanged)

    def parameter_names(self) -> tuple[str, ...]:
        return declared_names(self.node_class._declare_parameters)  # type: ignore[attr-defined]

    def parameter_defaults(self) -> dict[str, Any]:
        """Each parameter the node declares, with its declared default (the README's table lists them)."""
        return declared_defaults(self.node_class._declare_parameters)  # type: ignore[attr-defined]

    def main(self) -> None:
        if self.unbuffered:
            os.environ.setdefault("PYTHONUNBUFFERED", "1")
        main_wrapper(self.node_class)
