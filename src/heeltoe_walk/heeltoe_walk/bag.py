"""MCAP bags in ROS 2 CDR, the way ``rosbag2_storage_mcap`` writes them (no rclpy needed to write).

A walk run records every contract topic into one ``.mcap`` file that ``ros2 bag info/play``
(Jazzy's MCAP storage plugin opens a single ``.mcap`` file directly) and Foxglove open:

* MCAP profile ``ros2``; one schema per message type, named ``pkg/msg/Type``, encoding
  ``ros2msg``; channels with message encoding ``cdr``; messages are the raw CDR bytes a
  ``raw=True`` rclpy subscription hands over (or ``rclpy.serialization.serialize_message``).
* The schema data is the *complete* ``ros2msg`` definition (rosbag2's
  ``docs/message_definition_encoding.md``, built like ``LocalMessageDefinitionSource``): the
  type's ``.msg`` text, then for every nested type, depth first, each type once, dependencies of
  one message in sorted order, ``"\\n" + "=" * 80 + "\\n" + "MSG: pkg/Type\\n"`` and that type's
  ``.msg`` text.  Nested type names are written as the ``.msg`` file spells them; a name without
  a package means the same package (and a bare ``Header``, the ROS 1 spelling, ``std_msgs/Header``).
* Channel metadata ``offered_qos_profiles`` (rosbag2's YAML, version >= 9 spelling with policy
  names) so ``ros2 bag play`` re-offers latched topics as transient-local, and
  ``topic_type_hash`` (the RIHS01 hash from the type's ``.json`` description) when available.

Reading back: :func:`read_bag` decodes with ``mcap_ros2``'s dynamic decoder, i.e. from the schema
text alone (what Foxglove does); :func:`heeltoe_walk.ros.recorder.read_bag_rclpy` deserialises
into the real rclpy message classes, and :func:`read_bag_any` uses whichever decoder the ROS side
registered (:func:`set_decoder`).  No rclpy and no message package here (the rclpy message
classes: :func:`heeltoe_walk.ros.recorder.message_class`).
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from heeltoe_msgs_py.contract import ALL_TOPICS, QosSpec

__all__ = [
    "BagError",
    "BagWriter",
    "msg_definition",
    "split_type",
    "offered_qos_yaml",
    "read_bag",
    "read_bag_any",
    "set_decoder",
    "iter_raw",
    "bag_info",
]

SEPARATOR = "=" * 80
PRIMITIVE_TYPES = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string", "wstring",
    }
)
_TYPE_TOKEN = re.compile(r"^([A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*){0,2})")
_INFINITE_SEC, _INFINITE_NSEC = 9223372036, 854775807  # RMW_DURATION_INFINITE
LIBRARY = "heeltoe bag.py (mcap python writer)"


class BagError(ValueError):
    """A bag cannot be written or read: unknown type, missing definition, unknown topic, bad time."""


# ---- message definitions ------------------------------------------------------------------
def split_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, 'msg', Type)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise BagError(f"message type '{type_name}' is not of the form pkg/msg/Type or pkg/Type")


def _share_candidates(pkg: str) -> Iterator[Path]:
    try:  # the ament index, when AMENT_PREFIX_PATH is set (a sourced workspace)
        from ament_index_python.packages import get_package_share_directory

        yield Path(get_package_share_directory(pkg))
    except Exception:  # noqa: BLE001 - unset AMENT_PREFIX_PATH or unknown package: try prefixes
        pass
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            yield Path(prefix) / "share" / pkg
    yield Path(sys.prefix) / "share" / pkg
    try:  # <prefix>/lib/pythonX.Y/site-packages/<pkg>/__init__.py -> <prefix>/share/<pkg>
        spec = importlib.util.find_spec(pkg)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        yield Path(spec.origin).resolve().parents[4] / "share" / pkg


@cache
def _interface_file(pkg: str, ns: str, name: str, ext: str) -> Path | None:
    for share in _share_candidates(pkg):
        candidate = share / ns / f"{name}{ext}"
        if candidate.is_file():
            return candidate
    return None


@cache
def _msg_text(pkg: str, name: str) -> str:
    path = _interface_file(pkg, "msg", name, ".msg")
    if path is None:
        raise BagError(f"no definition {pkg}/msg/{name}.msg found under share/{pkg} (ament index or {sys.prefix})")
    return path.read_text()


def _resolve(token: str, package_context: str) -> tuple[str, tuple[str, str]]:
    """(name as written in the definition, canonical (pkg, Type)) of a non-primitive field type."""
    if "/" in token:
        pkg, _, name = split_type(token)
        return token, (pkg, name)
    if token == "Header" and _interface_file(package_context, "msg", "Header", ".msg") is None:
        return "std_msgs/Header", ("std_msgs", "Header")
    return f"{package_context}/{token}", (package_context, token)


def _dependencies(text: str, package_context: str) -> list[tuple[str, tuple[str, str]]]:
    """Nested (non-primitive) field types of one ``.msg`` text, sorted by their written name.

    Every non-comment line starts with a type: ``Type``, ``pkg/Type``, ``pkg/msg/Type``,
    optionally with an array suffix ``[]``, ``[N]``, ``[<=N]`` or a string bound ``<=N``;
    constants (``int32 X=1``) have primitive types.
    """
    found: dict[str, tuple[str, str]] = {}
    for raw_line in text.splitlines():
        line = raw_line.strip()
        if not line or line.startswith("#"):
            continue
        match = _TYPE_TOKEN.match(line)
        if match is None:
            continue
        token = match.group(1)
        if token in PRIMITIVE_TYPES:
            continue
        written, canonical = _resolve(token, package_context)
        found.setdefault(written, canonical)
    return sorted(found.items())


@cache
def msg_definition(type_name: str) -> str:
    """Complete ``ros2msg`` definition of ``type_name`` (``pkg/msg/Type``), rosbag2's layout.

    ``text(root) + Σ_dep ("\\n" + "="*80 + "\\n" + "MSG: " + dep + "\\n" + text(dep))`` with the
    dependencies visited depth first (a dependency's own dependencies follow it directly), each
    type once.
    """
    pkg, ns, name = split_type(type_name)
    if ns != "msg":
        raise BagError(f"'{type_name}' is not a message type (namespace '{ns}', expected 'msg')")
    seen: set[tuple[str, str]] = {(pkg, name)}

    def append(p: str, n: str) -> str:
        text = _msg_text(p, n)
        out = text
        for written, canonical in _dependencies(text, p):
            if canonical in seen:
                continue
            seen.add(canonical)
            out += "\n" + SEPARATOR + "\n" + f"MSG: {written}\n" + append(*canonical)
        return out

    return append(pkg, name)


@cache
def type_hash(type_name: str) -> str | None:
    """The type's RIHS01 hash from ``share/<pkg>/msg/<Type>.json`` (what Jazzy records), if any."""
    pkg, ns, name = split_type(type_name)
    path = _interface_file(pkg, ns, name, ".json")
    if path is None:
        return None
    try:
        data = json.loads(path.read_text())
        full = f"{pkg}/{ns}/{name}"
        for entry in data.get("type_hashes", []):
            if entry.get("type_name") == full:
                return str(entry["hash_string"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return None


def offered_qos_yaml(qos: QosSpec) -> str:
    """rosbag2's ``offered_qos_profiles`` YAML (serialisation version >= 9) for one publisher."""
    inf = f"\n    sec: {_INFINITE_SEC}\n    nsec: {_INFINITE_NSEC}"
    return (
        "- history: keep_last\n"
        f"  depth: {int(qos.depth)}\n"
        f"  reliability: {'reliable' if qos.reliable else 'best_effort'}\n"
        f"  durability: {'transient_local' if qos.transient_local else 'volatile'}\n"
        f"  deadline:{inf}\n"
        f"  lifespan:{inf}\n"
        "  liveliness: automatic\n"
        f"  liveliness_lease_duration:{inf}\n"
        "  avoid_ros_namespace_conventions: false"
    )


_CONTRACT_QOS = {spec.name: spec.qos for spec in ALL_TOPICS}


# ---- writing ------------------------------------------------------------------------------
@dataclass
class _Channel:
    channel_id: int
    type_name: str
    count: int = 0


class BagWriter:
    """Append-only MCAP writer of raw CDR messages (thread-safe).

    ``path`` is the ``.mcap`` file (its directory is created).  ``compression``: ``"zstd"``
    (rosbag2's default for MCAP), ``"lz4"`` or ``"none"``.
    """

    def __init__(self, path: str | os.PathLike[str], compression: str = "zstd", chunk_size: int = 1 << 20) -> None:
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise BagError(f"compression '{compression}' must be one of {sorted(kinds)}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = McapWriter(self._file, chunk_size=chunk_size, compression=kinds[compression])
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self._closed = False

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def add_topic(self, topic: str, type_name: str, qos: QosSpec | None = None) -> int:
        """Register ``topic`` with message type ``pkg/msg/Type``; returns its channel id.

        ``qos`` (default: the contract's QoS of that topic, else 'state') is stored as the
        offered QoS.  Registering the same topic again with the same type is a no-op.
        """
        pkg, ns, name = split_type(type_name)
        full = f"{pkg}/{ns}/{name}"
        definition = msg_definition(full)  # raises BagError before anything is written
        with self._lock:
            self._check_open()
            have = self._channels.get(topic)
            if have is not None:
                if have.type_name != full:
                    raise BagError(f"topic '{topic}' is registered as {have.type_name}, not {full}")
                return have.channel_id
            schema_id = self._schemas.get(full)
            if schema_id is None:
                schema_id = self._writer.register_schema(full, "ros2msg", definition.encode())
                self._schemas[full] = schema_id
            spec = qos or _CONTRACT_QOS.get(topic) or QosSpec("state", True, False, 10)
            metadata = {"offered_qos_profiles": offered_qos_yaml(spec)}
            rihs = type_hash(full)
            if rihs:
                metadata["topic_type_hash"] = rihs
            cid = self._writer.register_channel(topic, "cdr", schema_id, metadata)
            self._channels[topic] = _Channel(cid, full)
            return cid

    def write(self, topic: str, raw_cdr: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialised message (``log_time_ns``: receive time [ns])."""
        if log_time_ns < 0:
            raise BagError(f"log_time_ns = {log_time_ns} must be >= 0")
        with self._lock:
            self._check_open()
            ch = self._channels.get(topic)
            if ch is None:
                raise BagError(f"topic '{topic}' was not registered with add_topic()")
            self._writer.add_message(
                channel_id=ch.channel_id,
                log_time=int(log_time_ns),
                publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                data=bytes(raw_cdr),
                sequence=ch.count,
            )
            ch.count += 1

    def counts(self) -> dict[str, int]:
        """Messages written per registered topic."""
        with self._lock:
            return {t: c.count for t, c in self._channels.items()}

    def close(self) -> None:
        """Write the summary and footer and close the file (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path} is closed")


# ---- reading ------------------------------------------------------------------------------
def _topics_filter(topics: Iterable[str] | None) -> list[str] | None:
    return None if topics is None else list(topics)


def iter_raw(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, int, int, bytes]]:
    """(topic, schema name, log_time_ns, publish_time_ns, raw CDR) in log-time order."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        for schema, channel, message in reader.iter_messages(topics=_topics_filter(topics), log_time_order=True):
            name = schema.name if schema is not None else ""
            yield channel.topic, name, message.log_time, message.publish_time, message.data


def read_bag(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """{topic: [(log_time_ns, msg), ...]} decoded by ``mcap_ros2`` from the schema text alone."""
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list[tuple[int, Any]]] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=_topics_filter(topics), log_time_order=True
        ):
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


Decoder = Callable[[str | os.PathLike[str], Iterable[str] | None], dict[str, list[tuple[int, Any]]]]
_decoder: Decoder | None = None  # set by the ROS side (:func:`set_decoder`); None: mcap_ros2


def set_decoder(decoder: Decoder | None) -> None:
    """Make :func:`read_bag_any` decode with ``decoder(path, topics)`` (None: back to
    :func:`read_bag`).  The ROS side registers rclpy's deserialiser here
    (:func:`heeltoe_walk.ros.recorder.use_rclpy_decoder`), so this module needs no rclpy."""
    global _decoder
    _decoder = decoder


def read_bag_any(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """{topic: [(log_time_ns, msg), ...]} with the registered decoder (:func:`set_decoder`:
    walk.py registers rclpy's, faster and with the real message classes), else :func:`read_bag`
    (mcap_ros2).  The cores (metrics, rendering) read bags through this."""
    if _decoder is not None:
        return _decoder(path, topics)
    return read_bag(path, topics=topics)


def bag_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Summary like ``ros2 bag info``: start/end log time [ns], duration [s], per-topic type and count."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
    if summary is None:
        raise BagError(f"bag {path} has no summary (was the writer closed?)")
    stats = summary.statistics
    counts = dict(stats.channel_message_counts) if stats else {}
    topics = {}
    for cid, ch in summary.channels.items():
        schema = summary.schemas.get(ch.schema_id)
        topics[ch.topic] = {"type": schema.name if schema else "", "count": int(counts.get(cid, 0))}
    start = int(stats.message_start_time) if stats else 0
    end = int(stats.message_end_time) if stats else 0
    return {
        "path": str(path),
        "start_ns": start,
        "end_ns": end,
        "duration_s": (end - start) * 1e-9,
        "message_count": int(stats.message_count) if stats else 0,
        "topics": topics,
    }
