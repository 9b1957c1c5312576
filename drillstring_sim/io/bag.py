"""rosbag2-compatible MCAP bags without rosbag2: write, read, inspect, repair.

A bag is what ``ros2 bag record -s mcap`` writes on ROS 2 Jazzy: a directory
holding ``metadata.yaml`` (rosbag2 metadata version 9) and one or more
``<dirname>_<i>.mcap`` files.  Each MCAP file has

* profile ``ros2``; one Schema per message type, encoding ``ros2msg``, whose
  data is the full definition text rosbag2 builds (the type's ``.msg`` file,
  then each dependency after a line of 80 ``=`` and ``MSG: pkg/Type``);
* one Channel per topic, message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (YAML list) and ``topic_type_hash`` (RIHS01);
* Message records whose log time is the receive time and publish time the
  sender's time stamp [ns]; the data is the CDR bytes as received;
* a ``rosbag2`` Metadata record holding ``serialized_metadata`` at close.

Crash safety: the writer closes its chunk at least every ``flush_interval_s``
(default 0.25 s) and hands it to the operating system, so a process killed
with SIGKILL loses at most the last interval; :func:`repair` turns what is
left into a finished, indexed bag with a fresh ``metadata.yaml``.

This module needs no ROS: message definitions and type hashes are read from
the ``share/<pkg>/msg`` directories of the installed message packages.
"""

from __future__ import annotations

import math
import os
import re
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple

import yaml

from drillstring_sim.core.errors import DrillstringError

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_ID = "mcap"
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
ROS_DISTRO = "jazzy"
COMPRESSIONS = ("none", "zstd")
#: rmw's "infinite" duration as rosbag2 stores it (RMW_DURATION_INFINITE).
INFINITE_SEC, INFINITE_NSEC = 9223372036, 854775807
INFINITE_NS = INFINITE_SEC * 10**9 + INFINITE_NSEC
SEPARATOR = "=" * 80 + "\n"
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
               "int32", "uint32", "int64", "uint64", "string"}
# A field type at the start of a line of a .msg file ("pkg/Type[] name", "Type name").
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")


class BagError(DrillstringError):
    """A bag cannot be written, read or repaired; the message names the file and the problem."""


# --------------------------------------------------------------------------- message types


def _share_dirs() -> list[Path]:
    dirs = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    dirs.append(Path(sys.prefix) / "share")
    return dirs


def _interface_file(pkg: str, sub: str, name: str, suffix: str) -> Path:
    for share in _share_dirs():
        path = share / pkg / sub / f"{name}{suffix}"
        if path.is_file():
            return path
    raise BagError(f"message type {pkg}/{sub}/{name}: no {suffix} file in the installed packages")


def _split_type(type_name: str) -> tuple[str, str, str]:
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise BagError(f"message type {type_name!r} is not of the form pkg/msg/Type")
    return m.group(1), m.group(2) or "msg", m.group(3)


_definitions: dict[str, str] = {}


def message_definition(type_name: str) -> str:
    """The full ``ros2msg`` definition text rosbag2's MCAP plugin stores for ``type_name``.

    The type's ``.msg`` text, then for every dependency not seen before (sorted
    by name, depth first) a newline, a line of 80 ``=``, ``MSG: pkg/Type`` and
    that type's text.
    """
    if type_name in _definitions:
        return _definitions[type_name]
    seen: set[str] = set()

    def text_of(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"message type {type_name}: dependencies nested too deeply")
        pkg, sub, msg = _split_type(name)
        text = _interface_file(pkg, sub, msg, ".msg").read_text()
        deps = set()
        for field_type in _FIELD_TYPE.findall(text):
            if field_type in _PRIMITIVES:
                continue
            deps.add(field_type if "/" in field_type else f"{pkg}/{field_type}")
        out = text
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + SEPARATOR + f"MSG: {dep}\n" + text_of(dep, depth - 1)
        return out

    _definitions[type_name] = text_of(type_name, 50)
    return _definitions[type_name]


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from its installed ``.json`` type description."""
    import json

    pkg, sub, msg = _split_type(type_name)
    doc = json.loads(_interface_file(pkg, sub, msg, ".json").read_text())
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == f"{pkg}/{sub}/{msg}":
            return entry["hash_string"]
    raise BagError(f"message type {type_name}: no type hash in its .json description")


# --------------------------------------------------------------------------- QoS


@dataclass(frozen=True)
class Qos:
    """An offered QoS profile in rosbag2's metadata terms (durations in ns)."""

    history: str = "keep_last"  # keep_last | keep_all | system_default | unknown
    depth: int = 10
    reliability: str = "reliable"  # reliable | best_effort | system_default | unknown
    durability: str = "volatile"  # volatile | transient_local | system_default | unknown
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"  # automatic | manual_by_topic | system_default | unknown
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict:
        def dur(ns: int) -> dict:
            if ns >= INFINITE_NS:
                return {"sec": INFINITE_SEC, "nsec": INFINITE_NSEC}
            return {"sec": ns // 10**9, "nsec": ns % 10**9}

        return {"history": self.history, "depth": int(self.depth), "reliability": self.reliability,
                "durability": self.durability, "deadline": dur(self.deadline_ns),
                "lifespan": dur(self.lifespan_ns), "liveliness": self.liveliness,
                "liveliness_lease_duration": dur(self.liveliness_lease_duration_ns),
                "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions)}

    @classmethod
    def from_dict(cls, d: dict) -> "Qos":
        def dur(v) -> int:
            if not isinstance(v, dict):
                return INFINITE_NS
            return int(v.get("sec", 0)) * 10**9 + int(v.get("nsec", 0))

        def name(v, choices: tuple[str, ...]) -> str:
            if isinstance(v, int) and not isinstance(v, bool):  # version <= 8: rmw enum values
                return choices[v] if 0 <= v < len(choices) else "unknown"
            return str(v)

        return cls(history=name(d.get("history", "keep_last"), ("system_default", "keep_last", "keep_all")),
                   depth=int(d.get("depth", 10)),
                   reliability=name(d.get("reliability", "reliable"),
                                    ("system_default", "reliable", "best_effort")),
                   durability=name(d.get("durability", "volatile"),
                                   ("system_default", "transient_local", "volatile")),
                   deadline_ns=dur(d.get("deadline")), lifespan_ns=dur(d.get("lifespan")),
                   liveliness=name(d.get("liveliness", "automatic"),
                                   ("system_default", "automatic", "manual_by_node", "manual_by_topic")),
                   liveliness_lease_duration_ns=dur(d.get("liveliness_lease_duration")),
                   avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions", False)))


def dump_qos_list(profiles: Iterable[Qos]) -> str:
    """The ``offered_qos_profiles`` channel-metadata string (a YAML list, as rosbag2 dumps it)."""
    items = [q.to_dict() for q in profiles]
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False).rstrip("\n") if items else "[]"


def parse_qos_list(value) -> list[Qos]:
    """Offered QoS from metadata.yaml (a list) or MCAP channel metadata (a YAML string)."""
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value) if value.strip() else []
        except yaml.YAMLError:
            return []
    if not isinstance(value, list):
        return []
    return [Qos.from_dict(v) for v in value if isinstance(v, dict)]


# --------------------------------------------------------------------------- topics and metadata


@dataclass
class TopicInfo:
    name: str
    type: str
    offered_qos: list[Qos] = field(default_factory=list)
    type_hash: str = ""
    serialization_format: str = MESSAGE_ENCODING
    message_count: int = 0

    def metadata_entry(self) -> dict:
        return {"topic_metadata": {"name": self.name, "type": self.type,
                                   "serialization_format": self.serialization_format,
                                   "offered_qos_profiles": [q.to_dict() for q in self.offered_qos],
                                   "type_description_hash": self.type_hash},
                "message_count": int(self.message_count)}


@dataclass
class FileInfo:
    path: str
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0

    def add(self, t_ns: int) -> None:
        if self.message_count == 0:
            self.start_ns = self.end_ns = t_ns
        else:
            self.start_ns = min(self.start_ns, t_ns)
            self.end_ns = max(self.end_ns, t_ns)
        self.message_count += 1


def build_metadata(topics: Iterable[TopicInfo], files: list[FileInfo], *, compression: str = "none",
                   custom_data: dict[str, str] | None = None) -> dict:
    """The ``rosbag2_bagfile_information`` mapping of metadata.yaml (version 9)."""
    counted = [f for f in files if f.message_count]
    start = min((f.start_ns for f in counted), default=0)
    end = max((f.end_ns for f in counted), default=0)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_ID,
        "duration": {"nanoseconds": int(end - start)},
        "starting_time": {"nanoseconds_since_epoch": int(start)},
        "message_count": int(sum(f.message_count for f in files)),
        "topics_with_message_count": [t.metadata_entry() for t in topics],
        # MCAP compresses inside the file (chunk compression), which rosbag2 does not report here
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [{"path": f.path, "starting_time": {"nanoseconds_since_epoch": int(f.start_ns)},
                   "duration": {"nanoseconds": int(f.end_ns - f.start_ns)},
                   "message_count": int(f.message_count)} for f in files],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ROS_DISTRO,
    }


def _write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_metadata(bag_dir: Path, info: dict) -> None:
    text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False, default_flow_style=False)
    _write_text_atomic(Path(bag_dir) / METADATA_FILE, text)


# --------------------------------------------------------------------------- writer


class _McapFile:
    """One open MCAP file of a bag (mcap's Writer plus the rosbag2 schema/channel conventions)."""

    def __init__(self, path: Path, compression: str, chunk_size: int):
        from mcap.writer import CompressionType, Writer

        self.path = path
        self.stream = open(path, "xb")
        self.writer = Writer(self.stream, chunk_size=chunk_size,
                             compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.NONE)
        self.writer.start(profile=PROFILE, library=f"drillstring {LIBRARY_VERSION}")
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.info = FileInfo(path.name)
        self.bytes_hint = 0

    def add_topic(self, topic: TopicInfo, definition: str) -> None:
        if topic.type not in self.schemas:
            self.schemas[topic.type] = self.writer.register_schema(
                name=topic.type, encoding=SCHEMA_ENCODING, data=definition.encode())
        self.channels[topic.name] = self.writer.register_channel(
            topic=topic.name, message_encoding=topic.serialization_format,
            schema_id=self.schemas[topic.type],
            metadata={"offered_qos_profiles": dump_qos_list(topic.offered_qos),
                      "topic_type_hash": topic.type_hash})

    def size(self) -> int:
        return self.stream.tell()


try:
    from importlib.metadata import version as _version

    LIBRARY_VERSION = f"(python mcap {_version('mcap')})"
except Exception:  # noqa: BLE001 - only a label
    LIBRARY_VERSION = "(python mcap)"


class BagWriter:
    """Writes a rosbag2 bag directory, crash-safe by periodic flushing.

    ``compression``: ``none`` or ``zstd`` (MCAP chunk compression, as rosbag2's
    ``zstd_fast`` preset).  ``max_duration_s`` / ``max_size_bytes`` > 0 split
    the bag into ``<name>_1.mcap``, ``<name>_2.mcap``, ... like
    ``ros2 bag record --max-bag-duration/--max-bag-size``.
    """

    def __init__(self, path, *, compression: str = "none", chunk_size: int = 256 * 1024,
                 flush_interval_s: float = 0.25, max_duration_s: float = 0.0, max_size_bytes: int = 0,
                 custom_data: dict[str, str] | None = None):
        if compression not in COMPRESSIONS:
            raise BagError(f"compression={compression!r}: expected one of {', '.join(COMPRESSIONS)}")
        for name, value in (("flush_interval_s", flush_interval_s), ("max_duration_s", max_duration_s),
                            ("max_size_bytes", max_size_bytes)):
            if not (math.isfinite(value) and value >= 0):
                raise BagError(f"{name}={value!r}: must be a finite number >= 0")
        self.dir = Path(path)
        if self.dir.exists():
            raise BagError(f"output {self.dir} already exists (bags are never overwritten)")
        try:
            self.dir.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f"cannot create bag directory {self.dir}: {exc.strerror}") from None
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.flush_interval_s = float(flush_interval_s)
        self.max_duration_ns = int(max_duration_s * 1e9)
        self.max_size_bytes = int(max_size_bytes)
        self.custom_data = dict(custom_data or {})
        self.topics: dict[str, TopicInfo] = {}
        self._definitions: dict[str, str] = {}
        self._files: list[FileInfo] = []
        self._lock = threading.RLock()
        self._last_flush = time.monotonic()
        self._dirty = False
        self._closed = False
        self._file = self._open_file()

    # ----------------------------------------------------------------- topics
    def add_topic(self, name: str, type_name: str, offered_qos: Iterable[Qos] = (), *,
                  type_hash_: str | None = None, definition: str | None = None) -> TopicInfo:
        """Declare a topic (idempotent); definition and hash default to the installed ones."""
        with self._lock:
            if name in self.topics:
                return self.topics[name]
            if definition is None:
                definition = message_definition(type_name)
            if type_hash_ is None:
                try:
                    type_hash_ = type_hash(type_name)
                except BagError:
                    type_hash_ = ""
            topic = TopicInfo(name, type_name, list(offered_qos), type_hash_)
            self.topics[name] = topic
            self._definitions[type_name] = definition
            self._file.add_topic(topic, definition)
            return topic

    # ----------------------------------------------------------------- writing
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        with self._lock:
            if self._closed:
                raise BagError(f"bag {self.dir} is closed")
            f = self._file
            if self.max_duration_ns and f.info.message_count and \
                    log_time_ns - f.info.start_ns >= self.max_duration_ns:
                f = self.split()
            elif self.max_size_bytes and f.info.message_count and \
                    f.size() + f.bytes_hint >= self.max_size_bytes:
                f = self.split()
            try:
                channel = f.channels[topic]
            except KeyError:
                raise BagError(f"topic {topic!r} was not added to bag {self.dir}") from None
            f.writer.add_message(channel_id=channel, log_time=int(log_time_ns), data=data,
                                 publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                                 sequence=int(sequence) & 0xFFFFFFFF)
            f.bytes_hint += len(data) + 31
            f.info.add(int(log_time_ns))
            self.topics[topic].message_count += 1
            self._dirty = True
            self.maybe_flush()

    def maybe_flush(self) -> bool:
        """Flush when the last flush is older than ``flush_interval_s`` (call it from a timer too)."""
        with self._lock:
            if self._dirty and not self._closed and \
                    time.monotonic() - self._last_flush >= self.flush_interval_s:
                self.flush()
                return True
            return False

    def flush(self) -> None:
        """Close the current chunk and hand everything to the OS (survives SIGKILL of this process)."""
        with self._lock:
            if self._closed:
                return
            self._file.writer.flush()
            self._file.bytes_hint = 0
            self._last_flush = time.monotonic()
            self._dirty = False

    def split(self) -> _McapFile:
        """Finish the current file and continue in the next ``<name>_<i>.mcap``."""
        with self._lock:
            self._finish_file()
            self._file = self._open_file()
            for topic in self.topics.values():
                self._file.add_topic(topic, self._definitions[topic.type])
            write_metadata(self.dir, self.metadata())
            return self._file

    def metadata(self) -> dict:
        files = list(self._files)
        if not self._closed and self._file.info not in files:
            files.append(self._file.info)
        return build_metadata(self.topics.values(), files, compression=self.compression,
                              custom_data=self.custom_data)

    def close(self) -> dict:
        """Finish the file (summary, indexes, ``rosbag2`` metadata record) and write metadata.yaml."""
        with self._lock:
            if self._closed:
                return self.metadata()
            try:
                self._finish_file()
            finally:
                self._closed = True  # a failed finish (disk full) is not retried: repair salvages
            info = self.metadata()
            write_metadata(self.dir, info)
            return info

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    # ----------------------------------------------------------------- files
    def _open_file(self) -> _McapFile:
        path = self.dir / f"{self.dir.name}_{len(self._files)}.mcap"
        try:
            f = _McapFile(path, self.compression, self.chunk_size)
        except OSError as exc:
            raise BagError(f"cannot create {path}: {exc.strerror}") from None
        self._files.append(f.info)
        return f

    def _finish_file(self) -> None:
        f = self._file
        info = self.metadata()
        info["relative_file_paths"] = [f.info.path]
        info["files"] = [e for e in info["files"] if e["path"] == f.info.path]
        f.writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            info, sort_keys=False, default_flow_style=False)})
        f.writer.finish()
        f.stream.flush()
        os.fsync(f.stream.fileno())
        f.stream.close()


# --------------------------------------------------------------------------- reader


class BagMessage(NamedTuple):
    topic: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


def _mcap_error(path: Path, exc: BaseException) -> BagError:
    text = str(exc) or type(exc).__name__
    return BagError(f"{path}: damaged or not an MCAP file ({text.splitlines()[0][:160]}); "
                    f"try 'drillstring bag repair {path.parent if path.suffix == '.mcap' else path}'")


def _bag_files(path: Path) -> tuple[Path, dict | None, list[Path]]:
    """(bag dir, metadata or None, mcap files) for a bag directory or a single .mcap file."""
    if not path.exists():
        raise BagError(f"bag {path} not found")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path} is not a bag (expected a bag directory or a .mcap file)")
        return path.parent, None, [path]
    meta_path = path / METADATA_FILE
    meta = None
    if meta_path.is_file():
        meta = read_metadata(path)
        files = [path / p for p in meta.get("relative_file_paths", [])]
        missing = [p for p in files if not p.is_file()]
        if missing:
            raise BagError(f"bag {path}: file {missing[0].name} listed in metadata.yaml is missing")
        if meta.get("storage_identifier") != STORAGE_ID:
            raise BagError(f"bag {path}: storage {meta.get('storage_identifier')!r} is not supported "
                           f"(only {STORAGE_ID})")
    else:
        files = sorted(path.glob("*.mcap"), key=_file_index)
        if not files:
            raise BagError(f"{path} is not a bag (no {METADATA_FILE}, no .mcap file)")
    return path, meta, files


def _file_index(p: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)\.mcap$", p.name)
    return (int(m.group(1)) if m else 0, p.name)


def read_metadata(bag_dir) -> dict:
    path = Path(bag_dir) / METADATA_FILE
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise BagError(f"cannot read {path}: {exc.strerror}") from None
    except (yaml.YAMLError, UnicodeDecodeError):
        raise BagError(f"{path}: not valid YAML; run 'drillstring bag repair {bag_dir}'") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict) or not isinstance(info.get("relative_file_paths"), list):
        raise BagError(f"{path}: not a rosbag2 metadata file; run 'drillstring bag repair {bag_dir}'")
    return info


class BagReader:
    """Reads a bag directory (or one .mcap file) in log-time order, using the MCAP index.

    Any damage (truncation, flipped bytes, a missing summary) raises
    :class:`BagError` naming the file; :func:`repair` salvages such files.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.dir, self.metadata_yaml, self.files = _bag_files(self.path)
        self.topics: dict[str, TopicInfo] = {}
        self.schemas: dict[str, str] = {}
        self._summaries = []
        for f in self.files:
            self._summaries.append(self._summary(f))

    def _summary(self, path: Path):
        from mcap.reader import make_reader

        try:
            with open(path, "rb") as stream:
                reader = make_reader(stream)
                header = reader.get_header()
                summary = reader.get_summary()
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 - any parse failure of damaged data
            raise _mcap_error(path, exc) from None
        if header.profile != PROFILE:
            raise BagError(f"{path}: MCAP profile {header.profile!r} is not {PROFILE!r}")
        if summary is None or summary.statistics is None:
            raise BagError(f"{path}: unfinished MCAP file (no summary: the recorder was killed?); "
                           f"run 'drillstring bag repair {self.dir}'")
        size = path.stat().st_size
        for ci in summary.chunk_indexes:
            if ci.chunk_start_offset + ci.chunk_length > size:
                raise BagError(f"{path}: index points past the end of the file (truncated?); "
                               f"run 'drillstring bag repair {self.dir}'")
        counts = summary.statistics.channel_message_counts
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            type_name = schema.name if schema else ""
            if schema is not None:
                self.schemas.setdefault(type_name, schema.data.decode(errors="replace"))
            t = self.topics.get(ch.topic)
            if t is None:
                t = self.topics[ch.topic] = TopicInfo(
                    ch.topic, type_name, parse_qos_list(ch.metadata.get("offered_qos_profiles", "")),
                    ch.metadata.get("topic_type_hash", ""), ch.message_encoding)
            t.message_count += counts.get(cid, 0)
        return summary

    @property
    def start_ns(self) -> int:
        stats = [s.statistics for s in self._summaries if s.statistics.message_count]
        return min((s.message_start_time for s in stats), default=0)

    @property
    def end_ns(self) -> int:
        stats = [s.statistics for s in self._summaries if s.statistics.message_count]
        return max((s.message_end_time for s in stats), default=0)

    @property
    def message_count(self) -> int:
        return sum(s.statistics.message_count for s in self._summaries)

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order (file by file, as rosbag2 reads split bags)."""
        from mcap.reader import make_reader

        wanted = None if topics is None else set(topics)
        if wanted is not None and not wanted:
            return
        for path in self.files:
            try:
                with open(path, "rb") as stream:
                    reader = make_reader(stream, validate_crcs=True)
                    for _, channel, message in reader.iter_messages(
                            topics=None if wanted is None else list(wanted), starting_at=start_ns,
                            log_time_order=True):
                        yield BagMessage(channel.topic, message.data, message.log_time, message.publish_time)
            except (BagError, GeneratorExit):
                raise
            except Exception as exc:  # noqa: BLE001 - damaged data inside a chunk
                raise _mcap_error(path, exc) from None

    def decoded(self, topics: Iterable[str] | None = None):
        """(topic, log_time_ns, message object) with mcap-ros2-support's decoder (no ROS needed)."""
        from mcap_ros2.decoder import DecoderFactory

        factory = DecoderFactory()
        decoders = {}
        for m in self.messages(topics):
            dec = decoders.get(m.topic)
            if dec is None:
                from mcap.records import Schema

                t = self.topics[m.topic]
                schema = Schema(id=1, name=t.type, encoding=SCHEMA_ENCODING,
                                data=self.schemas[t.type].encode())
                dec = decoders[m.topic] = factory.decoder_for(MESSAGE_ENCODING, schema)
            yield m.topic, m.log_time_ns, dec(m.data)


# --------------------------------------------------------------------------- info


def _fmt_time(ns: int) -> str:
    sec, nsec = divmod(int(ns), 10**9)
    stamp = time.strftime("%b %d %Y %H:%M:%S", time.gmtime(sec))
    return f"{stamp}.{nsec:09d} ({sec}.{nsec:09d})"


def _fmt_size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n} B"


def info_text(path) -> str:
    """``ros2 bag info``-style summary of a bag (checks every file's index)."""
    reader = BagReader(path)
    size = sum(f.stat().st_size for f in reader.files)
    duration_ns = reader.end_ns - reader.start_ns
    lines = [
        f"Files:             {reader.files[0].name}",
        *[f"                   {f.name}" for f in reader.files[1:]],
        f"Bag size:          {_fmt_size(size)}",
        f"Storage id:        {STORAGE_ID}",
        f"ROS Distro:        {(reader.metadata_yaml or {}).get('ros_distro', 'unknown')}",
        f"Duration:          {duration_ns // 10**9}.{duration_ns % 10**9:09d}s",
        f"Start:             {_fmt_time(reader.start_ns)}",
        f"End:               {_fmt_time(reader.end_ns)}",
        f"Messages:          {reader.message_count}",
    ]
    width = max((len(t) for t in reader.topics), default=0)
    tw = max((len(t.type) for t in reader.topics.values()), default=0)
    for i, t in enumerate(sorted(reader.topics.values(), key=lambda t: t.name)):
        label = "Topic information: " if i == 0 else " " * 19
        lines.append(f"{label}Topic: {t.name:<{width}} | Type: {t.type:<{tw}} | Count: {t.message_count} | "
                     f"Serialization Format: {t.serialization_format}")
    if not reader.topics:
        lines.append("Topic information: ")
    if reader.metadata_yaml is None:
        lines.append(f"(no {METADATA_FILE}: run 'drillstring bag repair {reader.dir}' to write one)")
    return "\n".join(lines)


# --------------------------------------------------------------------------- repair


@dataclass
class FileSalvage:
    path: Path
    messages: int = 0
    intact: bool = False
    lost_chunks: int = 0
    stopped_at: int | None = None  # byte offset where reading stopped (damage), None if the end was reached
    reason: str = ""
    backup: Path | None = None


def _salvage_records(path: Path) -> tuple[dict, dict, list, list, FileSalvage]:
    """Schemas, channels, messages and foreign metadata records readable from a damaged MCAP file."""
    from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    result = FileSalvage(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: list[Metadata] = []
    size = path.stat().st_size
    footer_seen = False

    def take(rec) -> None:
        if isinstance(rec, Schema):
            schemas.setdefault(rec.id, rec)
        elif isinstance(rec, Channel):
            channels.setdefault(rec.id, rec)
        elif isinstance(rec, Message):
            messages.append(rec)

    with open(path, "rb") as stream:
        counting = _CountingStream(stream)
        reader = StreamReader(counting, emit_chunks=True, record_size_limit=max(size, 1))
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    try:
                        inner = breakup_chunk(rec, validate_crc=True)
                    except Exception:  # noqa: BLE001 - a damaged chunk is skipped, the rest kept
                        result.lost_chunks += 1
                        continue
                    for r in inner:
                        take(r)
                elif isinstance(rec, Metadata):
                    if rec.name != "rosbag2":
                        metadata.append(rec)
                elif isinstance(rec, Footer):
                    footer_seen = True
                elif isinstance(rec, DataEnd):
                    pass
                else:
                    take(rec)
        except Exception as exc:  # noqa: BLE001 - the first unreadable byte ends the salvage
            result.stopped_at = counting.offset
            result.reason = (str(exc) or type(exc).__name__).splitlines()[0][:160]
    # messages whose channel (or the channel's schema) was lost cannot be typed: drop them
    messages = [m for m in messages if m.channel_id in channels]
    result.messages = len(messages)
    result.intact = footer_seen and result.stopped_at is None and result.lost_chunks == 0
    return schemas, channels, messages, metadata, result


class _CountingStream:
    """Read-through wrapper that knows how far the reader got (for error messages)."""

    def __init__(self, stream):
        self._s = stream
        self.offset = 0

    def read(self, n=-1):
        data = self._s.read(n)
        self.offset += len(data)
        return data


@dataclass
class RepairReport:
    bag: Path
    files: list[FileSalvage]
    messages: int
    metadata_written: bool

    def text(self) -> str:
        lines = []
        for f in self.files:
            if f.intact:
                lines.append(f"{f.path.name}: intact, {f.messages} messages")
                continue
            what = []
            if f.stopped_at is not None:
                what.append(f"unreadable from byte {f.stopped_at} ({f.reason})")
            if f.lost_chunks:
                what.append(f"{f.lost_chunks} damaged chunk(s) skipped")
            if not what:
                what.append("unfinished (no summary)")
            lines.append(f"{f.path.name}: {'; '.join(what)}; salvaged {f.messages} messages"
                         + (f", original kept as {f.backup.name}" if f.backup else ""))
        lines.append(f"{self.bag}: {self.messages} messages, fresh {METADATA_FILE} written")
        return "\n".join(lines)


def _rewrite(f: Path, schemas, channels, messages, foreign, per_channel, topics, info, custom_data,
             compression: str) -> Path:
    """Write what was salvaged of ``f`` as a finished file in its place; the original becomes the returned backup."""
    from mcap.writer import CompressionType, Writer

    tmp = f.with_name(f.name + ".repair")
    with open(tmp, "wb") as out:
        w = Writer(out, chunk_size=1024 * 1024,
                   compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.NONE)
        w.start(profile=PROFILE, library=f"drillstring repair {LIBRARY_VERSION}")
        schema_ids = {}
        for sid, s in schemas.items():
            schema_ids[sid] = w.register_schema(name=s.name, encoding=s.encoding, data=s.data)
        channel_ids = {}
        for cid, ch in channels.items():
            channel_ids[cid] = w.register_channel(topic=ch.topic, message_encoding=ch.message_encoding,
                                                  schema_id=schema_ids.get(ch.schema_id, 0),
                                                  metadata=dict(ch.metadata))
        for m in messages:
            w.add_message(channel_id=channel_ids[m.channel_id], log_time=m.log_time, data=m.data,
                          publish_time=m.publish_time, sequence=m.sequence)
        for md in foreign:
            w.add_metadata(md.name, dict(md.metadata))
        file_meta = build_metadata(
            [TopicInfo(t.name, t.type, t.offered_qos, t.type_hash, t.serialization_format,
                       per_channel.get(cid, 0)) for cid, ch in channels.items()
             for t in [topics[ch.topic]]], [info], custom_data=custom_data)
        w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            file_meta, sort_keys=False, default_flow_style=False)})
        w.finish()
        out.flush()
        os.fsync(out.fileno())
    backup = f.with_name(f.name + ".orig")
    n = 1
    while backup.exists():
        backup = f.with_name(f"{f.name}.orig{n}")
        n += 1
    os.replace(f, backup)
    os.replace(tmp, f)
    return backup


def repair(path, *, compression: str = "none") -> RepairReport:
    """Salvage every MCAP file of a bag into a finished, indexed file and write a fresh metadata.yaml.

    Intact files are left as they are.  A damaged file is rewritten from what
    can be read (schemas, channels, every message of every chunk whose CRC
    holds, up to the first unreadable record); the original is kept beside it
    as ``<file>.orig`` so nothing is lost.
    """

    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {path} not found")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path} is not a bag (expected a bag directory or a .mcap file)")
        bag_dir, files = path.parent, [path]
    else:
        bag_dir = path
        files = sorted(path.glob("*.mcap"), key=_file_index)
        if not files:
            raise BagError(f"{path} is not a bag (no .mcap file to repair)")
    custom_data = None
    try:
        custom_data = read_metadata(bag_dir).get("custom_data") if (bag_dir / METADATA_FILE).is_file() else None
    except BagError:
        pass
    topics: dict[str, TopicInfo] = {}
    infos: list[FileInfo] = []
    salvages: list[FileSalvage] = []
    for f in files:
        try:
            schemas, channels, messages, foreign, result = _salvage_records(f)
        except OSError as exc:
            raise BagError(f"cannot read {f}: {exc.strerror}") from None
        salvages.append(result)
        info = FileInfo(f.name)
        messages.sort(key=lambda m: m.log_time)
        for m in messages:
            info.add(m.log_time)
        infos.append(info)
        per_channel: dict[int, int] = {}
        for m in messages:
            per_channel[m.channel_id] = per_channel.get(m.channel_id, 0) + 1
        for cid, ch in channels.items():
            schema = schemas.get(ch.schema_id)
            t = topics.get(ch.topic)
            if t is None:
                t = topics[ch.topic] = TopicInfo(
                    ch.topic, schema.name if schema else "",
                    parse_qos_list(ch.metadata.get("offered_qos_profiles", "")),
                    ch.metadata.get("topic_type_hash", ""), ch.message_encoding)
            t.message_count += per_channel.get(cid, 0)
        if result.intact:
            continue
        result.backup = _rewrite(f, schemas, channels, messages, foreign, per_channel, topics, info,
                                 custom_data, compression)
    meta = build_metadata(topics.values(), infos, custom_data=custom_data)
    write_metadata(bag_dir, meta)
    return RepairReport(bag_dir, salvages, meta["message_count"], True)
