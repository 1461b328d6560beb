"""Read rosbag2 MCAP bags (a bag directory or a single ``.mcap`` file), and repair them.

Reading never needs rclpy: messages are decoded with ``mcap_ros2`` from the definitions
stored in the bag. A file without a summary (a recording that was killed, a cut copy) is
read record by record up to the first damage; :func:`repair` writes a complete copy.
Every problem is a :class:`BagError` with a one-line message.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from ucika_ros.bag.errors import BagError

__all__ = ["Bag", "BagMessage", "TopicInfo", "open_bag", "repair"]

_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type: str
    data: bytes
    log_time: int       # ns
    publish_time: int   # ns

    @property
    def log_time_s(self) -> float:
        return self.log_time * 1e-9


@dataclass
class TopicInfo:
    name: str
    type: str
    message_count: int
    serialization_format: str = "cdr"
    offered_qos_profiles: Any = None
    type_hash: str = ""
    schema_encoding: str = ""
    definition: str = ""


@dataclass
class _Scan:
    """What a record-by-record pass over an MCAP file found."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    compression: set[str] = field(default_factory=set)
    complete: bool = False          # reached the footer
    bad_chunks: int = 0
    bad_records: int = 0            # unreadable metadata or attachment records
    stopped_at: str = ""            # where damage ended the pass ("" for a cut file)


_READ_ERRORS = (McapError, EOFError, struct.error, ValueError, UnicodeDecodeError, zlib.error,
                MemoryError, OverflowError, IndexError, KeyError, TypeError, AttributeError)


def _take(out: _Scan, record) -> None:
    if isinstance(record, Schema):
        out.schemas[record.id] = record
    elif isinstance(record, Channel):
        out.channels[record.id] = record
    elif isinstance(record, Message):
        out.messages.append(record)
    elif isinstance(record, Metadata):
        out.metadata.append(record)
    elif isinstance(record, Attachment):
        out.attachments.append(record)


def _take_chunk(out: _Scan, chunk: Chunk) -> None:
    try:
        inner = breakup_chunk(chunk, validate_crc=True)
    except _READ_ERRORS + (Exception,):  # corrupt compressed data or CRC mismatch
        out.bad_chunks += 1
        return
    if chunk.compression:
        out.compression.add(chunk.compression)
    for item in inner:
        _take(out, item)


def _scan(path: Path) -> _Scan:
    """Read the file record by record from the start, up to the footer or the first damage."""
    out = _Scan()
    size = path.stat().st_size
    with open(path, "rb") as stream:
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=False,
                              record_size_limit=max(size, 1))
        last_good = len(_MAGIC)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    _take_chunk(out, record)
                elif isinstance(record, Footer):
                    out.complete = True
                else:
                    _take(out, record)
                last_good = stream.tell()
        except _READ_ERRORS as err:
            out.complete = False
            # Running out of bytes near the end is a cut; anything else is damage.
            if isinstance(err, (EOFError, struct.error)) or "EndOfFile" in type(err).__name__:
                out.stopped_at = ""
            else:
                out.stopped_at = f"byte {last_good}"
    return out


def _scan_indexed(path: Path, summary) -> _Scan:
    """Read every chunk, metadata and attachment record the summary points to, skipping
    the damaged ones (the summary itself is intact)."""
    from mcap.data_stream import ReadDataStream

    out = _Scan(complete=True)
    out.schemas.update(summary.schemas)
    out.channels.update(summary.channels)
    with open(path, "rb") as stream:
        for index in summary.chunk_indexes:
            try:
                stream.seek(index.chunk_start_offset + 1 + 8)
                chunk = Chunk.read(ReadDataStream(stream))
            except _READ_ERRORS:
                out.bad_chunks += 1
                continue
            _take_chunk(out, chunk)
        for kind, indexes in ((Metadata, summary.metadata_indexes),
                              (Attachment, summary.attachment_indexes)):
            for index in indexes:
                try:
                    stream.seek(index.offset + 1 + 8)
                    _take(out, kind.read(ReadDataStream(stream)))
                except _READ_ERRORS:
                    out.bad_records += 1
    return out


def _load_metadata_yaml(path: Path) -> dict[str, Any]:
    try:
        tree = yaml.safe_load(path.read_text())
    except OSError as err:
        raise BagError(f"cannot read '{path}': {err.strerror or err}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise BagError(f"'{path}' is not valid YAML ({first}); "
                       f"'ucika bag repair {path.parent}' rewrites it from the .mcap") from None
    info = tree.get("rosbag2_bagfile_information") if isinstance(tree, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"'{path}' has no 'rosbag2_bagfile_information' mapping; "
                       f"'ucika bag repair {path.parent}' rewrites it from the .mcap")
    return info


def _yaml_qos(text: str) -> Any:
    try:
        return yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return text


class _File:
    """One MCAP file of a bag: its contents from the summary, or from a scan."""

    def __init__(self, path: Path, force_scan: bool = False):
        self.path = path
        self.notes: list[str] = []
        try:
            size = path.stat().st_size
            with open(path, "rb") as stream:
                head = stream.read(len(_MAGIC))
        except OSError as err:
            raise BagError(f"cannot read '{path}': {err.strerror or err}") from None
        self.size = size
        if size == 0:
            raise BagError(f"'{path}' is empty (0 bytes): not an MCAP file")
        if head != _MAGIC[:len(head)] or len(head) < len(_MAGIC):
            raise BagError(f"'{path}' is not an MCAP file (it does not start with the MCAP magic)")
        self.scan: _Scan | None = None
        self.summary = None
        self.compression: set[str] = set()
        self.header_library = ""
        summary = self._read_summary()
        if summary is not None and not force_scan:
            self._use_summary(summary)
        else:
            self._do_scan(summary, forced=force_scan)

    def _read_summary(self):
        try:
            with open(self.path, "rb") as stream:
                reader = make_reader(stream, validate_crcs=True)
                summary = reader.get_summary()
                self.header_library = reader.get_header().library
        except Exception:  # a cut or damaged end of file: fall back to the scan
            return None
        if summary is None or summary.statistics is None:
            return None
        return summary

    def _use_summary(self, summary) -> None:
        self.summary = summary
        self.schemas = dict(summary.schemas)
        self.channels = dict(summary.channels)
        stats = summary.statistics
        self.counts = {cid: int(n) for cid, n in stats.channel_message_counts.items()}
        self.message_count = int(stats.message_count)
        self.start_ns = int(stats.message_start_time) if self.message_count else None
        self.end_ns = int(stats.message_end_time) if self.message_count else None
        self.compression = {c.compression for c in summary.chunk_indexes if c.compression}
        self.chunk_count = len(summary.chunk_indexes)
        self.metadata, self.attachments = [], []
        try:
            with open(self.path, "rb") as stream:
                reader = make_reader(stream)
                self.metadata = list(reader.iter_metadata())
                self.attachments = list(reader.iter_attachments())
        except Exception:
            extra = _scan_indexed(self.path, summary)
            self.metadata, self.attachments = extra.metadata, extra.attachments
            self.notes.append(f"'{self.path.name}': {extra.bad_records} metadata or attachment "
                              f"record(s) are damaged and were skipped")

    def _do_scan(self, summary, forced: bool = False) -> None:
        if summary is not None and summary.chunk_indexes:
            scan = _scan_indexed(self.path, summary)
        else:  # no summary, or an unchunked file (rosbag2's "fastwrite" preset)
            scan = _scan(self.path)
        self.scan = scan
        scan.messages.sort(key=lambda m: m.log_time)
        self.schemas = scan.schemas
        self.channels = scan.channels
        self.metadata = scan.metadata
        self.attachments = scan.attachments
        self.compression = set(scan.compression)
        self.counts = {}
        for msg in scan.messages:
            self.counts[msg.channel_id] = self.counts.get(msg.channel_id, 0) + 1
        self.message_count = len(scan.messages)
        self.start_ns = scan.messages[0].log_time if scan.messages else None
        self.end_ns = scan.messages[-1].log_time if scan.messages else None
        self.chunk_count = None
        n = self.message_count
        skipped = f", skipped {scan.bad_chunks} damaged chunk(s)" if scan.bad_chunks else ""
        if scan.bad_records:
            skipped += f", skipped {scan.bad_records} damaged metadata/attachment record(s)"
        if not scan.complete and scan.stopped_at:
            self.notes.append(f"'{self.path.name}' is damaged at {scan.stopped_at}: its summary "
                              f"is missing; recovered {n} messages before the damage{skipped}")
        elif not scan.complete:
            self.notes.append(f"'{self.path.name}' is cut short or was not closed: its summary "
                              f"is missing; recovered {n} messages{skipped}")
        elif skipped:
            self.notes.append(f"'{self.path.name}' is damaged: recovered {n} messages{skipped}")
        elif not forced:
            self.notes.append(f"'{self.path.name}' has an unreadable summary; read it record "
                              f"by record ({n} messages)")

    @property
    def recovered(self) -> bool:
        return self.summary is None

    def type_of(self, channel_id: int) -> str:
        channel = self.channels.get(channel_id)
        schema = self.schemas.get(channel.schema_id) if channel is not None else None
        return schema.name if schema is not None else ""

    def iter_raw(self, topics: set[str] | None) -> Iterator[tuple[Channel, Message]]:
        if self.summary is None:
            assert self.scan is not None
            for msg in self.scan.messages:
                channel = self.channels.get(msg.channel_id)
                if channel is None or (topics is not None and channel.topic not in topics):
                    continue
                yield channel, msg
            return
        try:
            with open(self.path, "rb") as stream:
                reader = make_reader(stream, validate_crcs=True)
                for _schema, channel, msg in reader.iter_messages(
                        topics=sorted(topics) if topics is not None else None,
                        log_time_order=True):
                    yield channel, msg
        except BagError:
            raise
        except Exception as err:
            raise BagError(f"'{self.path}' is damaged ({type(err).__name__}: "
                           f"{str(err).splitlines()[0] if str(err) else 'unreadable chunk'}); "
                           f"'ucika bag repair' keeps the readable chunks") from None


class Bag:
    """An opened bag. Build with :func:`open_bag`."""

    def __init__(self, path: Path, files: list[_File], metadata: dict[str, Any] | None,
                 notes: list[str]):
        self.path = path
        self.files = files
        self.metadata = metadata  # rosbag2_bagfile_information, or None
        self.notes = list(notes)
        for f in files:
            self.notes.extend(f.notes)
        self.message_count = sum(f.message_count for f in files)
        starts = [f.start_ns for f in files if f.start_ns is not None]
        ends = [f.end_ns for f in files if f.end_ns is not None]
        self.start_ns = min(starts) if starts else None
        self.end_ns = max(ends) if ends else None
        self.topics: dict[str, TopicInfo] = {}
        meta_topics = {}
        if metadata:
            for entry in metadata.get("topics_with_message_count") or []:
                try:
                    meta_topics[entry["topic_metadata"]["name"]] = entry["topic_metadata"]
                except (KeyError, TypeError):
                    continue
        for f in files:
            for cid, channel in sorted(f.channels.items()):
                schema = f.schemas.get(channel.schema_id)
                info = self.topics.get(channel.topic)
                if info is None:
                    meta = meta_topics.get(channel.topic, {})
                    qos = meta.get("offered_qos_profiles") if meta else None
                    if qos is None:
                        qos = _yaml_qos(channel.metadata.get("offered_qos_profiles", ""))
                    info = TopicInfo(
                        name=channel.topic,
                        type=schema.name if schema is not None else str(meta.get("type", "")),
                        message_count=0,
                        serialization_format=channel.message_encoding,
                        offered_qos_profiles=qos,
                        type_hash=channel.metadata.get("topic_type_hash", "")
                        or str(meta.get("type_description_hash", "")),
                        schema_encoding=schema.encoding if schema is not None else "",
                        definition=schema.data.decode(errors="replace") if schema is not None else "")
                    self.topics[channel.topic] = info
                info.message_count += f.counts.get(cid, 0)
        if meta_topics:  # metadata.yaml's order, as ros2 bag info shows them
            order = {name: i for i, name in enumerate(meta_topics)}
            self.topics = dict(sorted(self.topics.items(),
                                      key=lambda kv: order.get(kv[0], len(order))))
        if metadata is not None:
            listed = metadata.get("message_count")
            if isinstance(listed, int) and listed != self.message_count:
                self.notes.append(
                    f"metadata.yaml lists {listed} messages but the MCAP data holds "
                    f"{self.message_count}; 'ucika bag repair {path}' rewrites it")
        self._decoders: dict[tuple[str, str], Any] = {}

    # -- summary --------------------------------------------------------------------------
    @property
    def recovered(self) -> bool:
        return any(f.recovered for f in self.files)

    @property
    def duration_ns(self) -> int:
        return (self.end_ns - self.start_ns) if self.start_ns is not None else 0

    @property
    def size(self) -> int:
        if self.path.is_dir():
            return sum(p.stat().st_size for p in self.path.iterdir() if p.is_file())
        return sum(f.size for f in self.files)

    @property
    def compression(self) -> str:
        """MCAP chunk compression (e.g. ``zstd``), plus rosbag2 file compression if any."""
        chunk = sorted(set().union(*(f.compression for f in self.files)))
        parts = [f"mcap chunks: {', '.join(chunk) if chunk else 'none'}"]
        if self.metadata and self.metadata.get("compression_format"):
            parts.append(f"rosbag2: {self.metadata.get('compression_format')} "
                         f"({self.metadata.get('compression_mode')})")
        return "; ".join(parts)

    @property
    def storage_identifier(self) -> str:
        return str((self.metadata or {}).get("storage_identifier", "mcap"))

    @property
    def ros_distro(self) -> str:
        return str((self.metadata or {}).get("ros_distro") or "")

    @property
    def custom_data(self) -> dict[str, str]:
        data = (self.metadata or {}).get("custom_data") or {}
        return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}

    @property
    def parameters_yaml(self) -> str | None:
        from ucika_ros.bag.writer import PARAMETERS_ATTACHMENT

        for f in self.files:
            for att in f.attachments:
                if att.name == PARAMETERS_ATTACHMENT:
                    return att.data.decode(errors="replace")
        return None

    @property
    def parameters(self) -> dict[str, Any]:
        """The run's parameter set (dotted names), from the attachment, the metadata record
        or custom_data, whichever is there; {} if the bag has none."""
        from ucika_ros.bag.writer import CUSTOM_DATA_PREFIX, PARAMETERS_METADATA

        text = self.parameters_yaml
        if text:
            try:
                from ucika_ros.model.parameters import parameters_from_params_tree

                return parameters_from_params_tree(yaml.safe_load(text)).to_flat()
            except Exception:
                pass
        for f in self.files:
            for record in f.metadata:
                if record.name == PARAMETERS_METADATA:
                    return {k: _parse_scalar(v) for k, v in record.metadata.items()}
        return {k[len(CUSTOM_DATA_PREFIX):]: _parse_scalar(v)
                for k, v in self.custom_data.items() if k.startswith(CUSTOM_DATA_PREFIX)}

    def require_messages(self, topics: Iterable[str] | None = None) -> None:
        if self.message_count == 0:
            raise BagError(f"bag '{self.path}' holds no messages")
        for topic in topics or ():
            self.topic(topic)

    def topic(self, name: str) -> TopicInfo:
        info = self.topics.get(name)
        if info is None and not name.startswith("/"):
            info = self.topics.get("/" + name)
        if info is None:
            known = ", ".join(sorted(self.topics)) or "none"
            # repr: a name with a newline or control characters stays on one line
            raise BagError(f"bag '{self.path}' has no topic {name!r} (topics: {known})")
        return info

    # -- messages -------------------------------------------------------------------------
    def messages(self, topics: Iterable[str] | str | None = None) -> Iterator[BagMessage]:
        """Raw messages in log-time order (per file), optionally of some topics only."""
        wanted = None
        if topics is not None:
            topics = [topics] if isinstance(topics, str) else list(topics)
            wanted = {self.topic(t).name for t in topics}
        for f in self.files:
            for channel, msg in f.iter_raw(wanted):
                yield BagMessage(channel.topic, f.type_of(channel.id) or
                                 self.topics[channel.topic].type, msg.data,
                                 msg.log_time, msg.publish_time)

    def decoder(self, topic: str):
        """A function CDR bytes -> message object (attribute access, field order kept)."""
        info = self.topic(topic)
        key = (info.type, info.definition)
        decoder = self._decoders.get(key)
        if decoder is not None:
            return decoder
        from mcap_ros2._dynamic import generate_dynamic

        definition, encoding = info.definition, info.schema_encoding
        if not definition or encoding != "ros2msg":
            # No usable definition stored in the bag: try the installed one.
            from ucika_ros.bag.typedefs import UnknownTypeError, type_info

            try:
                installed = type_info(info.type)
            except UnknownTypeError as err:
                raise BagError(f"topic '{info.name}': cannot decode type '{info.type}': the bag "
                               f"stores no ros2msg definition and {err}") from None
            definition = installed.definition
        import contextlib
        import io

        try:
            with contextlib.redirect_stderr(io.StringIO()):  # its parser prints on errors
                types = generate_dynamic(info.type, definition)
            decoder = types[info.type]
        except Exception as err:
            raise BagError(f"topic '{info.name}': the stored definition of '{info.type}' "
                           f"cannot be parsed ({type(err).__name__}: {err})") from None
        self._decoders[key] = decoder
        return decoder

    def decoded(self, topics: Iterable[str] | str | None = None) -> Iterator[tuple[BagMessage, Any]]:
        """(raw message, decoded message) pairs; decoding failures are BagErrors."""
        decoders: dict[str, Any] = {}
        for raw in self.messages(topics):
            decode = decoders.get(raw.topic)
            if decode is None:
                decode = decoders[raw.topic] = self.decoder(raw.topic)
            try:
                msg = decode(raw.data)
            except Exception as err:
                raise BagError(f"a message on '{raw.topic}' at log time {raw.log_time_s:.9f} s "
                               f"cannot be decoded as {raw.type} ({type(err).__name__})") from None
            yield raw, msg


def _parse_scalar(text: str) -> Any:
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text) if text.lstrip("-").isdigit() else float(text)
    except ValueError:
        return text


def open_bag(path: str | Path, *, force_scan: bool = False) -> Bag:
    """Open a bag directory (with or without metadata.yaml) or one ``.mcap`` file."""
    p = Path(path)
    if not p.exists():
        raise BagError(f"no bag at '{p}': no such file or directory")
    notes: list[str] = []
    metadata = None
    if p.is_dir():
        meta_path = p / "metadata.yaml"
        if meta_path.is_file():
            metadata = _load_metadata_yaml(meta_path)
            storage = metadata.get("storage_identifier")
            if storage not in ("mcap", None):
                raise BagError(f"bag '{p}' uses storage '{storage}'; only 'mcap' bags can be read")
            names = metadata.get("relative_file_paths") or []
            if not isinstance(names, list) or not names:
                raise BagError(f"'{meta_path}' lists no files (relative_file_paths)")
            paths = []
            for name in names:
                candidate = p / str(name)
                if not candidate.is_file() and (p / Path(str(name)).name).is_file():
                    candidate = p / Path(str(name)).name
                if not candidate.is_file():
                    raise BagError(f"bag '{p}': metadata.yaml lists '{name}', which is missing")
                paths.append(candidate)
        else:
            mcaps = sorted(q for q in p.glob("*.mcap") if q.is_file())
            if not mcaps:
                raise BagError(f"'{p}' is not a bag: it has no metadata.yaml and no .mcap file")
            if len(mcaps) > 1:
                raise BagError(f"'{p}' has no metadata.yaml and {len(mcaps)} .mcap files; "
                               f"name one of them")
            notes.append(f"'{p}' has no metadata.yaml; reading its only MCAP file "
                         f"'{mcaps[0].name}'")
            paths = [mcaps[0]]
    else:
        paths = [p]
    files = [_File(q, force_scan=force_scan) for q in paths]
    if metadata is None:
        # A single file: rosbag2 keeps a copy of metadata.yaml in the 'rosbag2' record.
        for record in files[0].metadata:
            if record.name == "rosbag2" and "serialized_metadata" in record.metadata:
                try:
                    loaded = yaml.safe_load(record.metadata["serialized_metadata"])
                    if isinstance(loaded, dict):
                        metadata = loaded
                except yaml.YAMLError:
                    pass
        if metadata is not None:
            metadata = dict(metadata)
            metadata.pop("message_count", None)  # a copy: do not report it as a mismatch
    return Bag(p, files, metadata, notes)


@dataclass
class RepairReport:
    output: Path
    messages: int
    topics: int
    notes: list[str]
    backup: list[Path]


def repair(path: str | Path, output: str | Path | None = None) -> RepairReport:
    """Rebuild a bag from what can be read of its MCAP data.

    The readable messages (every complete chunk, damaged chunks skipped), schemas, channels,
    attachments and metadata records are copied into a new, complete MCAP file (summary,
    indexes) and metadata.yaml is written anew. With ``output`` the result is a new bag
    directory; without, a bag directory is repaired in place (the old files are kept as
    ``*.bak``) and a lone ``.mcap`` file becomes the bag directory ``<stem>_repaired``.
    """
    import os
    import shutil

    from ucika_ros.bag.writer import BagWriter, CUSTOM_DATA_PREFIX, PARAMETERS_METADATA

    src = Path(path)
    bag = open_bag(src, force_scan=True)
    if len(bag.files) != 1:
        raise BagError(f"bag '{src}' has {len(bag.files)} files; repair handles one")
    f = bag.files[0]
    in_place = output is None and src.is_dir()
    if output is not None:
        target = Path(output)
    elif src.is_dir():
        target = src.parent / f".{src.name}.repair-{os.getpid()}"
    else:
        target = src.with_name(f"{src.stem}_repaired")
    mcap_name = f.path.name if in_place else None
    if target.exists():
        raise BagError(f"'{target}' already exists; choose another output")
    old_custom = bag.custom_data
    try:
        with BagWriter(target, mcap_name=mcap_name) as out:
            for key, value in old_custom.items():
                out.set_custom_data(key, value)
            for record in f.metadata:
                if record.name == "rosbag2":
                    continue
                out.add_metadata(record.name, record.metadata)
                if record.name == PARAMETERS_METADATA:
                    for key, value in record.metadata.items():
                        out.set_custom_data(CUSTOM_DATA_PREFIX + key, value)
            for att in f.attachments:
                out.add_attachment(att.name, att.media_type, att.data)
            for cid, channel in sorted(f.channels.items()):
                schema = f.schemas.get(channel.schema_id)
                info = bag.topics[channel.topic]
                out.add_raw_topic(
                    channel.topic, schema.name if schema is not None else info.type,
                    schema.encoding if schema is not None else "",
                    schema.data if schema is not None else b"",
                    channel.metadata.get("topic_type_hash", info.type_hash),
                    info.offered_qos_profiles if isinstance(info.offered_qos_profiles, list)
                    else channel.metadata.get("offered_qos_profiles", ""),
                    message_encoding=channel.message_encoding)
            for channel, msg in f.iter_raw(None):
                out.write(channel.topic, out.topics[channel.topic], msg.data, msg.log_time,
                          msg.publish_time)
            count, ntopics = out.message_count, len(out.topics)
    except BagError:
        shutil.rmtree(target, ignore_errors=True)
        raise
    backups: list[Path] = []
    if in_place:
        for old in (f.path, src / "metadata.yaml"):
            if old.exists():
                bak = old.with_name(old.name + ".bak")
                n = 1
                while bak.exists():
                    bak = old.with_name(f"{old.name}.bak{n}")
                    n += 1
                old.rename(bak)
                backups.append(bak)
        for new in target.iterdir():
            new.rename(src / new.name)
        target.rmdir()
        target = src
    return RepairReport(target, count, ntopics, list(bag.notes), backups)
