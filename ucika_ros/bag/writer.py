"""Write rosbag2 (Jazzy, metadata version 9) bags with MCAP storage.

Layout, as ``ros2 bag record -s mcap -o <dir>`` writes it::

    <dir>/metadata.yaml          rosbag2_bagfile_information, version 9
    <dir>/<name>_0.mcap          profile "ros2", one schema per type (ros2msg), one
                                 channel per topic (cdr, offered_qos_profiles,
                                 topic_type_hash), zstd-compressed chunks, summary, indexes

The MCAP records are written by the ``mcap`` library; this module only decides what goes
in them. Chunks go to the file as soon as they are full (the file is opened unbuffered),
so a crash loses at most the chunk in progress; ``flush()`` ends a chunk early.

Many messages at once (``message_records`` and ``write_records``, the offline writer's
path): the message records are laid out as numpy rows (the fields ``mcap.records.Message``
writes) and handed to the ``mcap`` writer's chunk in progress in one piece per chunk, its
message indexes, statistics and chunk boundaries kept as ``add_message`` keeps them, so the
file is the same byte for byte (test_bag_bulk.py). ``mcap.writer.Writer`` has no public way
to take a block of records: this reaches its chunk builder (checked when the writer is
opened, and the record layout against ``Message.write`` once per process); without it,
the records go through ``add_message`` one by one.
"""

from __future__ import annotations

import errno
import functools
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml
from mcap.opcode import Opcode
from mcap.records import Message, MessageIndex
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer

import ucika_ros
from ucika_ros.bag.errors import BagError
from ucika_ros.bag.typedefs import normalize_type, type_info

__all__ = [
    "BagWriter",
    "QosProfile",
    "DEFAULT_QOS",
    "qos_to_dicts",
    "qos_string",
    "PARAMETERS_METADATA",
    "PARAMETERS_ATTACHMENT",
    "CUSTOM_DATA_PREFIX",
    "PARAMETERS_PROFILE",
    "DEFAULT_CHUNK_SIZE",
]

#: mcap C++ writer's default chunk size, which rosbag2 uses.
DEFAULT_CHUNK_SIZE = 768 * 1024
PARAMETERS_METADATA = "ucika_ros/parameters"
PARAMETERS_ATTACHMENT = "parameters.yaml"
CUSTOM_DATA_PREFIX = "ucika_ros.parameters."
#: custom_data key of the profile (config/profiles/<name>.yaml) the parameter set was built on.
PARAMETERS_PROFILE = "ucika_ros.parameters_profile"
ROS_DISTRO = "jazzy"
METADATA_VERSION = 9

# RMW_DURATION_INFINITE as rosbag2 writes it.
_INFINITE = {"sec": 9223372036, "nsec": 854775807}


@dataclass(frozen=True)
class QosProfile:
    """An offered QoS profile, in the words rosbag2 (metadata version 9) uses."""

    history: str = "keep_last"  # keep_last | keep_all | system_default | unknown
    depth: int = 10
    reliability: str = "reliable"  # reliable | best_effort | ...
    durability: str = "volatile"  # volatile | transient_local | ...
    liveliness: str = "automatic"
    avoid_ros_namespace_conventions: bool = False
    deadline_ns: int | None = None  # None: infinite
    lifespan_ns: int | None = None
    liveliness_lease_duration_ns: int | None = None

    @staticmethod
    def _time(ns: int | None) -> dict[str, int]:
        if ns is None:
            return dict(_INFINITE)
        return {"sec": int(ns) // 1_000_000_000, "nsec": int(ns) % 1_000_000_000}

    def to_dict(self) -> dict[str, Any]:
        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": self._time(self.deadline_ns),
            "lifespan": self._time(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": self._time(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_rclpy(cls, qos: Any) -> "QosProfile":
        """From an ``rclpy.qos.QoSProfile`` (e.g. ``TopicEndpointInfo.qos_profile``)."""

        def name(policy: Any) -> str:
            return str(getattr(policy, "name", policy)).lower()

        def ns(duration: Any) -> int | None:
            value = getattr(duration, "nanoseconds", duration)
            return None if value is None else int(value)

        return cls(
            history=name(qos.history),
            depth=int(qos.depth),
            reliability=name(qos.reliability),
            durability=name(qos.durability),
            liveliness=name(qos.liveliness),
            avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
            deadline_ns=ns(qos.deadline),
            lifespan_ns=ns(qos.lifespan),
            liveliness_lease_duration_ns=ns(qos.liveliness_lease_duration),
        )


#: rclpy's default publisher profile (depth 10, reliable, volatile).
DEFAULT_QOS = QosProfile()


def qos_to_dicts(profiles: QosProfile | list[QosProfile] | None) -> list[dict[str, Any]]:
    if profiles is None:
        profiles = [DEFAULT_QOS]
    elif isinstance(profiles, QosProfile):
        profiles = [profiles]
    return [p.to_dict() for p in profiles]


def qos_string(profiles: QosProfile | list[QosProfile] | None) -> str:
    """The channel metadata value: rosbag2's ``serialize_rclcpp_qos_vector`` (YAML text)."""
    if isinstance(profiles, list):
        profiles = tuple(profiles)
    try:
        return _qos_text(profiles)
    except TypeError:  # unhashable: not cached
        return _qos_text.__wrapped__(profiles)


@functools.lru_cache(maxsize=256)
def _qos_text(profiles: QosProfile | tuple[QosProfile, ...] | None) -> str:
    # (cached: a graph's topics share a few profiles, and PyYAML's emitter costs ~1-4 ms a
    # topic at a recorder's start)
    listed = list(profiles) if isinstance(profiles, tuple) else profiles
    return yaml.safe_dump(qos_to_dicts(listed), sort_keys=False, default_flow_style=False).rstrip("\n")


class _IndentedDumper(yaml.SafeDumper):
    """Block sequences indented under their key, as yaml-cpp writes metadata.yaml."""

    def increase_indent(self, flow: bool = False, indentless: bool = False):
        return super().increase_indent(flow, False)


def dump_metadata_yaml(info: Mapping[str, Any]) -> str:
    return yaml.dump(
        {"rosbag2_bagfile_information": dict(info)},
        Dumper=_IndentedDumper,
        sort_keys=False,
        default_flow_style=False,
        width=1 << 20,
    )


def _param_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


class _SafeFile:
    """Unbuffered file for the mcap writer: each write goes to the OS at once.

    On a failed write (disk full, I/O error) the file is cut back to the end of the last
    complete write, so it still ends on a record boundary and stays readable.
    """

    def __init__(self, path: Path):
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0
        self.failed: OSError | None = None

    def _os_write(self, fd: int, data: memoryview) -> int:  # patched by tests
        return os.write(fd, data)

    def write(self, data: bytes) -> int:
        if self.failed is not None:
            raise self.failed
        view = memoryview(data)
        done = 0
        try:
            while done < len(view):
                done += self._os_write(self._fd, view[done:])
        except OSError as err:
            self.failed = err
            try:
                os.ftruncate(self._fd, self._pos)
            except OSError:
                pass
            raise
        self._pos += done
        return done

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


#: An MCAP message record up to its data, as ``mcap.records.Message.write`` lays it out:
#: opcode, record length (the bytes after it), channel id, sequence, log and publish time.
RECORD_HEAD = np.dtype(
    [
        ("opcode", "u1"),
        ("length", "<u8"),
        ("channel", "<u2"),
        ("sequence", "<u4"),
        ("log_time", "<u8"),
        ("publish_time", "<u8"),
    ]
)
_MESSAGE_OPCODE = 0x05
#: RECORD_HEAD as a struct, for the few records of a live writer's burst (write_batch).
_RECORD_HEAD_STRUCT = struct.Struct("<BQHIQQ")
_HEAD_CHECKED: bool | None = None  # RECORD_HEAD is what Message.write gives (None: not yet checked)


def _record_head_matches() -> bool:
    """Whether RECORD_HEAD + data is the mcap library's own message record (once per process)."""
    global _HEAD_CHECKED
    if _HEAD_CHECKED is None:
        from mcap.data_stream import RecordBuilder

        builder = RecordBuilder()
        data = bytes(range(7))
        Message(
            channel_id=513, log_time=(1 << 40) + 3, data=data, publish_time=(1 << 50) + 5, sequence=0
        ).write(builder)
        head = np.zeros(1, dtype=RECORD_HEAD)
        head["opcode"], head["length"], head["channel"] = _MESSAGE_OPCODE, RECORD_HEAD.itemsize - 9 + 7, 513
        head["log_time"], head["publish_time"] = (1 << 40) + 3, (1 << 50) + 5
        same = builder.end() == head.tobytes() + data
        pairs = [(5, 7), ((1 << 60) + 1, 2), (3, (1 << 33) + 9)]
        MessageIndex(channel_id=513, records=list(pairs)).write(builder)
        plain = builder.end()
        _BlockIndex(channel_id=513, records=[pairs[0], np.array(pairs[1:], dtype="<u8")]).write(builder)
        _HEAD_CHECKED = same and builder.end() == plain
    return _HEAD_CHECKED


class _BlockIndex(MessageIndex):
    """A chunk's message index of one channel whose ``records`` hold, besides the
    (log time, offset) pairs ``add_message`` appends, (k, 2) uint64 arrays of k such pairs
    (a block of messages): written in their order, as ``MessageIndex.write`` writes pairs."""

    def entries(self) -> np.ndarray:
        parts, pairs = [], []
        for item in self.records:
            if isinstance(item, np.ndarray):
                if pairs:
                    parts.append(np.array(pairs, dtype="<u8").reshape(-1, 2))
                    pairs = []
                parts.append(item)
            else:
                pairs.append(item)
        if pairs:
            parts.append(np.array(pairs, dtype="<u8").reshape(-1, 2))
        return np.concatenate(parts).astype("<u8", copy=False) if parts else np.zeros((0, 2), "<u8")

    def write(self, stream) -> None:
        entries = self.entries()
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(entries.size * 8)
        stream.write(entries.tobytes())
        stream.finish_record()


class _ChunkFeed:
    """Message records into an ``mcap.writer.Writer``'s chunk in progress, a chunk's worth at
    a time, with what ``Writer.add_message`` does per message: the chunk's message indexes
    and times, the file's statistics, a chunk finished after the message that takes it past
    ``chunk_size``. None from ``of`` when the writer is not the one this was written for
    (mcap 1.6's chunked writer)."""

    def __init__(self, writer: Writer):
        self.builder = writer._Writer__chunk_builder  # type: ignore[attr-defined]
        self.statistics = writer._Writer__statistics  # type: ignore[attr-defined]
        self.chunk_size = int(writer._Writer__chunk_size)  # type: ignore[attr-defined]
        self.finish_chunk = writer._Writer__finalize_chunk  # type: ignore[attr-defined]
        for name in ("record_writer", "message_indices", "num_messages", "message_start_time"):
            getattr(self.builder, name)
        for name in ("message_count", "channel_message_counts", "message_start_time", "message_end_time"):
            getattr(self.statistics, name)

    @classmethod
    def of(cls, writer: Writer) -> "_ChunkFeed | None":
        if not _record_head_matches():
            return None
        try:
            return cls(writer)
        except AttributeError:
            return None

    def add(self, records, channels: np.ndarray, times: np.ndarray, sizes: np.ndarray, done) -> None:
        """Append the records (bytes, one after another) of messages on ``channels`` (mcap ids)
        at log ``times``, record k ``sizes[k]`` bytes long; ``done(k)`` after every chunk
        finished (k records so far)."""
        view = memoryview(records)
        ends = np.cumsum(sizes)
        m, first, byte0 = len(sizes), 0, 0
        while first < m:
            builder = self.builder
            base = builder.count
            # add_message finishes the chunk after the message that takes it past chunk_size
            last = int(np.searchsorted(ends[first:], self.chunk_size - base + byte0, side="right")) + first
            stop = min(last + 1, m)
            byte1 = int(ends[stop - 1])
            offsets = base + (ends[first:stop] - sizes[first:stop] - byte0)
            self._index(builder, channels[first:stop], times[first:stop], offsets)
            builder.record_writer.write(view[byte0:byte1])
            first, byte0 = stop, byte1
            if builder.count > self.chunk_size:
                self.finish_chunk()
                done(first)

    def add_messages(
        self, channels: list[int], data: list, log_times: list[int], publish_times: list[int]
    ) -> None:
        """Append the messages (``data[k]`` on mcap channel ``channels[k]`` at ``log_times[k]``,
        published at ``publish_times[k]``, sequence 0) as ``add_message`` would, one after
        another: what a live writer's burst needs, in plain Python (a few messages: numpy's
        per-call cost would be more than the records). The records go to the chunk in one
        write per chunk. An OSError raised says how many messages were done (``err.done``)."""
        builder = self.builder
        stats = self.statistics
        indices = builder.message_indices
        by_channel = stats.channel_message_counts
        chunk_size = self.chunk_size
        pack = _RECORD_HEAD_STRUCT.pack
        head = _RECORD_HEAD_STRUCT.size
        parts: list = []
        count = builder.count
        # add_message's running times and counts, kept in locals and stored once
        n_chunk, chunk_start, chunk_end = (
            builder.num_messages,
            builder.message_start_time,
            builder.message_end_time,
        )
        n_all, all_start, all_end = stats.message_count, stats.message_start_time, stats.message_end_time

        def store(builder, n_chunk, chunk_start, chunk_end, n_all, all_start, all_end) -> None:
            # the running figures back into the chunk and the statistics, the records written
            builder.num_messages, builder.message_start_time = n_chunk, chunk_start
            builder.message_end_time = chunk_end
            stats.message_count, stats.message_start_time, stats.message_end_time = n_all, all_start, all_end
            builder.record_writer.write(b"".join(parts))

        k = 0
        for channel, item, log, publish in zip(channels, data, log_times, publish_times):
            k += 1
            index = indices.get(channel)
            if index is None:
                # (written in one piece when the chunk ends: MessageIndex writes pair by pair)
                index = indices[channel] = _BlockIndex(channel_id=channel, records=[])
            index.records.append((log, count))
            by_channel[channel] += 1
            if n_chunk == 0 or log < chunk_start:
                chunk_start = log
            if log > chunk_end:
                chunk_end = log
            if n_all == 0 or log < all_start:
                all_start = log
            if log > all_end:
                all_end = log
            n_chunk += 1
            n_all += 1
            parts.append(pack(_MESSAGE_OPCODE, head - 9 + len(item), channel, 0, log, publish))
            parts.append(item)
            count += head + len(item)
            if count > chunk_size:  # add_message ends the chunk after the message that fills it
                store(builder, n_chunk, chunk_start, chunk_end, n_all, all_start, all_end)
                parts.clear()
                try:
                    self.finish_chunk()
                except OSError as err:
                    err.done = k
                    raise
                builder = self.builder
                indices = builder.message_indices
                count = builder.count
                n_chunk, chunk_start, chunk_end = 0, 0, 0
        if parts:
            store(builder, n_chunk, chunk_start, chunk_end, n_all, all_start, all_end)

    def _index(self, builder, channels: np.ndarray, times: np.ndarray, offsets: np.ndarray) -> None:
        n = len(channels)
        low, high = int(times.min()), int(times.max())
        start = low if builder.num_messages == 0 else min(builder.message_start_time, low)
        builder.message_start_time, builder.message_end_time = start, max(builder.message_end_time, high)
        builder.num_messages += n
        stats = self.statistics
        start = low if stats.message_count == 0 else min(stats.message_start_time, low)
        stats.message_start_time, stats.message_end_time = start, max(stats.message_end_time, high)
        stats.message_count += n
        # channels in the order of their first message (the dicts' order is the files')
        ids, first_at, counts = np.unique(channels, return_index=True, return_counts=True)
        order = np.argsort(first_at, kind="stable")
        for k in order.tolist():
            channel = int(ids[k])
            stats.channel_message_counts[channel] += int(counts[k])
            index = builder.message_indices.get(channel)
            if not isinstance(index, _BlockIndex):
                # (the same place in the dict: one add_message gave may be there already)
                index = builder.message_indices[channel] = _BlockIndex(
                    channel_id=channel, records=list(index.records) if index else []
                )
            mine = channels == channel
            index.records.append(np.stack([times[mine], offsets[mine]], axis=1).astype("<u8"))


@dataclass
class _Topic:
    name: str
    type: str
    qos: list[dict[str, Any]]
    type_hash: str
    channel_id: int
    count: int = 0


class BagWriter:
    """A rosbag2 bag directory being written.

    >>> with BagWriter("out/run1", parameters=params) as bag:
    ...     bag.write("/odom", "nav_msgs/msg/Odometry", cdr_bytes, log_time_ns)

    ``parameters`` (``Parameters`` or a flat dict of dotted names) is stored three ways: an
    MCAP metadata record ``ucika_ros/parameters``, an attachment ``parameters.yaml`` (a ROS
    params file) and ``custom_data`` entries ``ucika_ros.parameters.<name>`` of
    metadata.yaml. The profile the set was built on (``Parameters.profile``), when known, is
    the params file's ``profile`` line and ``custom_data`` ``ucika_ros.parameters_profile``.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        parameters: Any = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "zstd",
        custom_data: Mapping[str, str] | None = None,
        qos: Mapping[str, QosProfile | list[QosProfile]] | None = None,
        mcap_name: str | None = None,
    ):
        self.path = Path(path)
        if self.path.exists():
            raise BagError(
                f"bag '{self.path}' already exists; choose another output directory or remove it first"
            )
        try:
            compression_type = {
                "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE,
                "": CompressionType.NONE,
            }[compression.lower()]
        except KeyError:
            raise BagError(f"unknown compression '{compression}' (zstd, lz4 or none)") from None
        self.compression = "" if compression_type is CompressionType.NONE else compression.lower()
        self.mcap_name = mcap_name or f"{self.path.name}_0.mcap"
        self.mcap_path = self.path / self.mcap_name
        try:
            self.path.mkdir(parents=True)
            self._file = _SafeFile(self.mcap_path)
        except OSError as err:
            raise BagError(f"cannot create bag '{self.path}': {err.strerror or err}") from None
        self._qos_overrides = dict(qos or {})
        self._topics: dict[str, _Topic] = {}
        self._handles: list[_Topic] = []  # write_sequence's topics, by handle
        self._schemas: dict[str, int] = {}
        self._custom_data: dict[str, str] = {k: str(v) for k, v in (custom_data or {}).items()}
        self.message_count = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.closed = False
        self._writer = Writer(
            self._file,
            chunk_size=int(chunk_size),
            compression=compression_type,
            index_types=IndexType.ALL,
            use_chunking=True,
            use_statistics=True,
            use_summary_offsets=True,
            enable_crcs=True,
        )
        self._feed = _ChunkFeed.of(self._writer)  # write_records' way into the chunks (None: add_message)
        self._header_end = None  # file offset after the header: nothing readable before
        self._guard(
            self._writer.start,
            profile="ros2",
            library=f"ucika_ros {ucika_ros.__version__}; {LIBRARY_IDENTIFIER}",
        )
        self._header_end = self._file.tell()
        self.parameters: dict[str, Any] = {}
        self.profile: str | None = None
        if parameters is not None:
            self._store_parameters(parameters)

    # -- errors ---------------------------------------------------------------------------
    def _guard(self, func, *args, **kwargs):
        try:
            return func(*args, **kwargs)
        except OSError as err:
            self._abort(err)

    def _abort(self, err: OSError):
        self.closed = True
        self._file.close()
        what = "the disk is full" if err.errno == errno.ENOSPC else (err.strerror or str(err))
        written = self._file.tell()
        if self._header_end is None or written <= self._header_end:
            failure = BagError(
                f"writing bag '{self.path}' failed ({what}) before anything was stored: "
                f"'{self.mcap_name}' holds {written} bytes and no message; nothing to repair"
            )
        else:
            failure = BagError(
                f"writing bag '{self.path}' failed ({what}) after {self.message_count} "
                f"messages; '{self.mcap_name}' is cut at the last complete chunk and can be "
                f"read; run 'ucika bag repair {self.path}' once there is space"
            )
        failure.reason = what  # for repair, whose output is a temporary directory
        raise failure from None

    # -- parameters -----------------------------------------------------------------------
    def set_parameters(self, parameters: Any, profile: str | None = None) -> None:
        """Store the run's parameter set (once; for a writer opened without one). ``profile``
        (a shipped profile's name) labels it, else ``parameters.profile`` if it has one."""
        if self.closed:
            raise BagError(f"bag '{self.path}' is closed")
        if self.parameters:
            raise BagError(f"bag '{self.path}' already holds a parameter set")
        self._store_parameters(parameters, profile)

    def _store_parameters(self, parameters: Any, profile: str | None = None) -> None:
        import dataclasses

        from ucika_ros.model.parameters import Parameters, check_profile_name, dump_parameters

        if isinstance(parameters, Parameters):
            params_obj = parameters
        else:
            params_obj = Parameters(dict(parameters))
        if profile is not None:
            params_obj = dataclasses.replace(params_obj, profile=check_profile_name(profile))
        flat = params_obj.to_flat()
        self.parameters = dict(flat)
        self.profile = params_obj.profile
        text = dump_parameters(
            params_obj,
            header="Parameters of the run recorded in this bag "
            "(ROS 2 params file; ucika simulate --params FILE)",
        )
        self._guard(
            self._writer.add_metadata,
            PARAMETERS_METADATA,
            {name: _param_text(value) for name, value in flat.items()},
        )
        self._guard(
            self._writer.add_attachment, 0, 0, PARAMETERS_ATTACHMENT, "application/yaml", text.encode()
        )
        for name, value in flat.items():
            self._custom_data[CUSTOM_DATA_PREFIX + name] = _param_text(value)
        if params_obj.profile is not None:
            self._custom_data[PARAMETERS_PROFILE] = params_obj.profile

    # -- topics and messages --------------------------------------------------------------
    def add_topic(self, topic: str, type_name: str, qos: QosProfile | list[QosProfile] | None = None) -> None:
        """Declare a topic (done by ``write`` on first use). A topic has one type."""
        if self.closed:
            raise BagError(f"bag '{self.path}' is closed")
        name = normalize_type(type_name)
        existing = self._topics.get(topic)
        if existing is not None:
            if existing.type != name:
                raise BagError(f"topic '{topic}' is already recorded as {existing.type}, not {name}")
            return
        info = type_info(name)
        schema_id = self._schemas.get(name)
        if schema_id is None:
            schema_id = self._guard(
                self._writer.register_schema, name=name, encoding=info.encoding, data=info.definition.encode()
            )
            self._schemas[name] = schema_id
        profiles = qos if qos is not None else self._qos_overrides.get(topic)
        channel_id = self._guard(
            self._writer.register_channel,
            topic=topic,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={"offered_qos_profiles": qos_string(profiles), "topic_type_hash": info.type_hash},
        )
        self._topics[topic] = _Topic(topic, name, qos_to_dicts(profiles), info.type_hash, channel_id)

    def add_raw_topic(
        self,
        topic: str,
        type_name: str,
        encoding: str,
        definition: bytes,
        type_hash: str,
        qos_profiles: list[dict[str, Any]] | str,
        message_encoding: str = "cdr",
    ) -> None:
        """Declare a topic with a given schema (``repair`` copies them from a damaged file)."""
        if topic in self._topics:
            return
        if isinstance(qos_profiles, str):
            from ucika_ros.bag import bounded_yaml

            try:
                loaded = bounded_yaml.load(qos_profiles) if qos_profiles else []
            except yaml.YAMLError:
                loaded = []  # not rosbag2's text: the topic is copied without its QoS
            qos_profiles = loaded if isinstance(loaded, list) else []
        key = f"{type_name}\0{encoding}\0{definition!r}"
        schema_id = self._schemas.get(key)
        if schema_id is None:
            schema_id = self._guard(
                self._writer.register_schema, name=type_name, encoding=encoding, data=definition
            )
            self._schemas[key] = schema_id
        qos_text = (
            yaml.safe_dump(qos_profiles, sort_keys=False, default_flow_style=False).rstrip("\n")
            if qos_profiles
            else ""
        )
        channel_id = self._guard(
            self._writer.register_channel,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata={"offered_qos_profiles": qos_text, "topic_type_hash": type_hash},
        )
        self._topics[topic] = _Topic(topic, type_name, list(qos_profiles), type_hash, channel_id)

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        self._guard(self._writer.add_attachment, 0, 0, name, media_type, data)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._guard(self._writer.add_metadata, name, dict(data))

    def set_custom_data(self, key: str, value: str) -> None:
        self._custom_data[str(key)] = str(value)

    def write(
        self, topic: str, type_name: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Append one CDR-serialized message (times in ns; publish time defaults to log time)."""
        entry = self._topics.get(topic)
        if entry is None or (type_name != entry.type and normalize_type(type_name) != entry.type):
            self.add_topic(topic, type_name)
            entry = self._topics[topic]
        if self.closed:
            raise BagError(f"bag '{self.path}' is closed")
        if type(log_time_ns) is not int:  # noqa: E721 - the common case skips the conversion
            log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise BagError(f"topic '{topic}': negative log time {log_time_ns} ns")
        if publish_time_ns is None:
            publish = log_time_ns
        else:
            publish = publish_time_ns if type(publish_time_ns) is int else int(publish_time_ns)  # noqa: E721
        try:
            self._writer.add_message(entry.channel_id, log_time_ns, data, publish)
        except OSError as err:
            self._abort(err)
        entry.count += 1
        self.message_count += 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        if self.end_ns is None or log_time_ns > self.end_ns:
            self.end_ns = log_time_ns

    def channel(self, topic: str, type_name: str) -> int:
        """A handle for :meth:`write_sequence`: the topic declared (as by ``write``)."""
        entry = self._topics.get(topic)
        if entry is None or normalize_type(type_name) != entry.type:
            self.add_topic(topic, type_name)
            entry = self._topics[topic]
        for h, known in enumerate(self._handles):
            if known is entry:
                return h
        self._handles.append(entry)
        return len(self._handles) - 1

    def write_sequence(self, handles: list[int], data: list[bytes], log_times: list[int]) -> None:
        """Append many CDR-serialized messages in the given order: message k on the topic of
        ``handles[k]`` (from :meth:`channel`), log and publish time ``log_times[k]`` [ns, int].
        What ``write`` does per message, with the checks and counts done once per call
        (:meth:`write_batch` with the log times as the publish times)."""
        self.write_batch(handles, data, log_times, log_times)

    def write_batch(
        self, handles: list[int], data: list, log_times: list[int], publish_times: list[int]
    ) -> None:
        """Append messages in the given order: message k (CDR bytes) on the topic of
        ``handles[k]`` (from :meth:`channel`) at log time ``log_times[k]``, publish time
        ``publish_times[k]`` [ns, ints]. The file is the one :meth:`write` writes for each in
        turn (the same records, indexes, statistics and chunks); the chunk in progress
        takes the records in one piece (a live recorder's burst)."""
        if self.closed:
            raise BagError(f"bag '{self.path}' is closed")
        m = len(handles)
        if not (m == len(data) == len(log_times) == len(publish_times)):
            raise ValueError("as many handles, messages, log and publish times are needed")
        if m == 0:
            return
        if any(type(t) is not int for t in log_times) or any(type(t) is not int for t in publish_times):  # noqa: E721
            raise BagError("log and publish times must be integers [ns]")  # ints only: no silent rounding
        low, high = min(log_times), max(log_times)
        if low < 0:
            raise BagError(
                f"topic '{self._handles[handles[log_times.index(low)]].name}': negative log time {low} ns"
            )
        entries = self._handles
        channels = [entries[h].channel_id for h in handles]
        feed = self._feed
        done = 0
        try:
            if feed is not None:
                feed.add_messages(channels, data, log_times, publish_times)
            else:
                add = self._writer.add_message
                for channel, d, t, p in zip(channels, data, log_times, publish_times):
                    add(channel, t, d, p)
                    done += 1
        except OSError as err:
            done = getattr(err, "done", done)
            for h in handles[:done]:
                entries[h].count += 1
            self.message_count += done
            self._abort(err)
        for h in handles:
            entries[h].count += 1
        self.message_count += m
        if self.start_ns is None or low < self.start_ns:
            self.start_ns = low
        if self.end_ns is None or high > self.end_ns:
            self.end_ns = high

    def message_records(self, handle: int, log_times: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(n, 31 + size) uint8: the MCAP message records of n messages on the topic of
        ``handle`` (from :meth:`channel`), row i the CDR bytes ``rows[i]`` (an (n, size) uint8
        array) at log and publish time ``log_times[i]`` [ns], sequence 0: what
        ``mcap.records.Message.write`` writes for each. For :meth:`write_records`."""
        rows = np.asarray(rows, dtype=np.uint8)
        times = np.asarray(log_times)
        if rows.ndim != 2 or times.shape != (len(rows),):
            raise ValueError("an (n, size) array of messages and n log times are needed")
        if times.dtype.kind not in "iu":
            raise BagError("log times must be integers [ns]")
        if len(times) and int(times.min()) < 0:
            raise BagError(f"topic '{self._handles[handle].name}': negative log time {int(times.min())} ns")
        head = RECORD_HEAD.itemsize
        out = np.empty((len(rows), head + rows.shape[1]), dtype=np.uint8)
        fields = out[:, :head].view(RECORD_HEAD)[:, 0] if len(rows) else np.zeros(0, RECORD_HEAD)
        fields["opcode"] = _MESSAGE_OPCODE
        fields["length"] = head - 9 + rows.shape[1]
        fields["channel"] = self._handles[handle].channel_id
        fields["sequence"] = 0
        fields["log_time"] = times
        fields["publish_time"] = times
        out[:, head:] = rows
        return out

    def write_records(self, records, handles: np.ndarray, log_times: np.ndarray, sizes: np.ndarray) -> None:
        """Append message records in the given order: ``records`` the bytes of m records
        from :meth:`message_records`, one after another, record k on the topic of
        ``handles[k]`` at ``log_times[k]`` [ns], ``sizes[k]`` bytes long. The file is the one
        :meth:`write_sequence` writes for the same messages; the records are checked against
        the handles, times and sizes first."""
        if self.closed:
            raise BagError(f"bag '{self.path}' is closed")
        handles = np.asarray(handles, dtype=np.int64)
        times = np.asarray(log_times)
        sizes = np.asarray(sizes, dtype=np.int64)
        m = len(handles)
        if not (times.shape == sizes.shape == (m,)):
            raise ValueError("as many handles, times and sizes are needed")
        if m == 0:
            return
        if times.dtype.kind not in "iu":
            raise BagError("log times must be integers [ns]")
        view = memoryview(records).cast("B")
        head = RECORD_HEAD.itemsize
        if int(sizes.min()) < head or int(sizes.sum()) != view.nbytes:
            raise ValueError("the records' sizes do not add up to the bytes given")
        if int(handles.min()) < 0 or int(handles.max()) >= len(self._handles):
            raise ValueError("a handle that channel() did not give")
        channels = np.array([entry.channel_id for entry in self._handles], dtype=np.int64)[handles]
        starts = np.cumsum(sizes) - sizes
        buf = np.frombuffer(view, dtype=np.uint8)
        heads = buf[starts[:, None] + np.arange(head)].view(RECORD_HEAD)[:, 0]
        if not (
            np.all(heads["opcode"] == _MESSAGE_OPCODE)
            and np.array_equal(heads["length"], sizes - 9)
            and np.array_equal(heads["channel"], channels)
            and np.array_equal(heads["log_time"], times)
            and np.array_equal(heads["publish_time"], times)
        ):
            raise ValueError("the records do not match their handles, times and sizes")
        low, high = int(times.min()), int(times.max())
        if low < 0:
            raise BagError(
                f"topic '{self._handles[int(handles[int(np.argmin(times))])].name}': negative log time {low} ns"
            )
        done = 0

        def finished(k: int) -> None:
            nonlocal done
            done = k

        feed = self._feed
        try:
            if feed is not None:
                feed.add(view, channels, times, sizes, finished)
            else:
                add = self._writer.add_message
                for k, (channel, t, at, size) in enumerate(
                    zip(channels.tolist(), times.tolist(), starts.tolist(), sizes.tolist())
                ):
                    add(channel, t, view[at + head : at + size].tobytes(), t)
                    done = k + 1
        except OSError as err:
            self._count_array(handles[:done])
            self.message_count += done
            self._abort(err)
        self._count_array(handles)
        self.message_count += m
        if self.start_ns is None or low < self.start_ns:
            self.start_ns = low
        if self.end_ns is None or high > self.end_ns:
            self.end_ns = high

    def _count(self, handles: list[int]) -> None:
        from collections import Counter

        for h, k in Counter(handles).items():
            self._handles[h].count += k

    def _count_array(self, handles: np.ndarray) -> None:
        for h, k in enumerate(np.bincount(handles, minlength=len(self._handles)).tolist()):
            self._handles[h].count += k

    def topic_count(self, topic: str) -> int:
        """Messages written on ``topic`` so far (0 for a topic not in the bag)."""
        entry = self._topics.get(topic)
        return 0 if entry is None else entry.count

    def flush(self) -> None:
        """End the chunk in progress and hand it to the OS (it survives a crash after this)."""
        if not self.closed:
            self._guard(self._writer.flush)

    # -- metadata -------------------------------------------------------------------------
    def metadata(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping for what has been written so far."""
        start = self.start_ns or 0
        duration = (self.end_ns - self.start_ns) if self.start_ns is not None else 0
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": t.qos,
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": t.count,
                }
                for t in self._topics.values()
            ],
            # rosbag2_compression's file/message compression: none. (MCAP chunk compression
            # is a storage detail, visible in the MCAP file, not here.)
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.mcap_name],
            "files": [
                {
                    "path": self.mcap_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": self.message_count,
                }
            ],
            "custom_data": dict(self._custom_data) or None,
            "ros_distro": ROS_DISTRO,
        }

    def close(self) -> None:
        """Write the summary and metadata.yaml. Safe to call twice."""
        if self.closed:
            return
        info = self.metadata()
        # rosbag2's MCAP storage keeps a copy of the bag metadata in the file itself.
        # (libyaml's emitter when there is one: the copy is read back by YAML parsers only,
        # and the Python emitter was most of a small bag's close)
        serialized = yaml.dump(
            info,
            Dumper=getattr(yaml, "CSafeDumper", _IndentedDumper),
            sort_keys=False,
            default_flow_style=False,
            width=1 << 20,
        )
        self._guard(self._writer.add_metadata, "rosbag2", {"serialized_metadata": serialized})
        self._guard(self._writer.finish)
        self.closed = True
        try:
            self._file.fsync()
        except OSError:
            pass
        self._file.close()
        try:
            (self.path / "metadata.yaml").write_text(dump_metadata_yaml(info))
        except OSError as err:
            raise BagError(
                f"cannot write '{self.path / 'metadata.yaml'}': "
                f"{err.strerror or err}; the .mcap file is complete, "
                f"run 'ucika bag repair {self.path}'"
            ) from None

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.closed:
            return
        self.close()

    @property
    def topics(self) -> dict[str, str]:
        return {t.name: t.type for t in self._topics.values()}
