"""Read rosbag2 MCAP bags (a bag directory or a single ``.mcap`` file), and repair them.

Reading never needs rclpy: messages are decoded with ``mcap_ros2`` from the definitions
stored in the bag. A file without a summary (a recording that was killed, a cut copy) is
read record by record up to the first damage; :func:`repair` writes a complete copy.
Every problem is a :class:`BagError` with a one-line message.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from ucika_ros.bag import bounded_yaml
from ucika_ros.bag.errors import BagError

__all__ = ["Bag", "BagLimits", "BagMessage", "TopicInfo", "open_bag", "repair"]

_MAGIC = b"\x89MCAP0\r\n"
_MIB = 1 << 20


def _env_int(name: str, default: int) -> int:
    try:
        value = int(os.environ.get(name, ""))
    except ValueError:
        return default
    return value if value > 0 else default


@dataclass(frozen=True)
class BagLimits:
    """What one MCAP file may make the reader hold, against decompression bombs.

    A chunk may inflate to at most ``max_chunk_bytes``, and beyond 1 MiB to at most
    ``max_inflation`` times its compressed size; a file may hold at most ``max_messages``
    messages. rosbag2 writes 768 KiB chunks (zstd: 3-20x); defaults from
    ``UCIKA_BAG_MAX_CHUNK_MIB``, ``UCIKA_BAG_MAX_INFLATION`` and ``UCIKA_BAG_MAX_MESSAGES``,
    else 64 MiB, 1000x and 20 million. Exceeding one is a BagError that names the option.
    """

    max_chunk_bytes: int = 64 * _MIB
    max_inflation: int = 1000
    max_messages: int = 20_000_000

    @classmethod
    def from_environment(cls) -> "BagLimits":
        return cls(
            max_chunk_bytes=_env_int("UCIKA_BAG_MAX_CHUNK_MIB", 64) * _MIB,
            max_inflation=_env_int("UCIKA_BAG_MAX_INFLATION", 1000),
            max_messages=_env_int("UCIKA_BAG_MAX_MESSAGES", 20_000_000),
        )

    #: A chunk up to this size may inflate at any ratio (rosbag2 writes 768 KiB chunks; one of
    #: identical small messages compresses ~1500x).
    ANY_RATIO_BYTES = 1 << 20

    def chunk_cap(self, compressed: int) -> int:
        return min(self.max_chunk_bytes, max(compressed * self.max_inflation, self.ANY_RATIO_BYTES))

    def too_many(self, path: Path) -> BagError:
        return BagError(
            f"'{path}' holds more than {self.max_messages} messages, the limit per "
            f"file (raise it with --max-messages N or UCIKA_BAG_MAX_MESSAGES)"
        )


def _short(text: str, limit: int = 200) -> str:
    """repr of a name for a message: one line, and not a megabyte of it."""
    shown = repr(text)
    return shown if len(shown) <= limit else f"{shown[:limit]}... ({len(text)} characters)"


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type: str
    data: bytes
    log_time: int  # ns
    publish_time: int  # ns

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
    complete: bool = False  # reached the footer
    bad_chunks: int = 0
    bad_records: int = 0  # unreadable metadata or attachment records
    stopped_at: str = ""  # where damage ended the pass ("" for a cut file)
    limits: BagLimits = field(default_factory=BagLimits)
    path: Path = Path()


_READ_ERRORS = (
    McapError,
    EOFError,
    struct.error,
    ValueError,
    UnicodeDecodeError,
    zlib.error,
    MemoryError,
    OverflowError,
    IndexError,
    KeyError,
    TypeError,
    AttributeError,
)


def _take(out: _Scan, record) -> None:
    if isinstance(record, Schema):
        out.schemas[record.id] = record
    elif isinstance(record, Channel):
        out.channels[record.id] = record
    elif isinstance(record, Message):
        out.messages.append(record)
        if len(out.messages) > out.limits.max_messages:
            raise out.limits.too_many(out.path)
    elif isinstance(record, Metadata):
        out.metadata.append(record)
    elif isinstance(record, Attachment):
        out.attachments.append(record)


def _inflate(chunk: Chunk, limits: BagLimits, where: str) -> bytes | bytearray:
    """The chunk's records, decompressed at most to the limits (a chunk that would inflate
    beyond them is a BagError: a decompression bomb, or a chunk far larger than rosbag2's)."""
    cap = limits.chunk_cap(len(chunk.data))
    mib = f"{limits.max_chunk_bytes / _MIB:g} MiB"

    def bomb(size: str) -> BagError:
        return BagError(
            f"{where}: a chunk inflates to {size}, more than the {mib} or "
            f"{limits.max_inflation}x its compressed size accepted (raise the limits "
            f"with --max-chunk-mib N / --max-inflation N, or UCIKA_BAG_MAX_CHUNK_MIB / "
            f"UCIKA_BAG_MAX_INFLATION)"
        )

    if chunk.uncompressed_size > cap:
        raise bomb(f"{chunk.uncompressed_size / _MIB:.1f} MiB (as its header says)")
    if chunk.compression in ("zstd", "lz4"):
        # In blocks, so that what is held never exceeds the cap by more than one block.
        out = bytearray()
        if chunk.compression == "zstd":
            import zstandard

            with zstandard.ZstdDecompressor().stream_reader(chunk.data) as stream:
                while len(out) <= cap:
                    block = stream.read(_MIB)
                    if not block:
                        break
                    out += block
        else:
            import lz4.frame

            inflater = lz4.frame.LZ4FrameDecompressor()
            block = inflater.decompress(chunk.data, max_length=_MIB)
            out += block
            while len(out) <= cap and not inflater.eof and block:
                block = inflater.decompress(b"", max_length=_MIB)
                out += block
        data = out  # (not copied to bytes: at the cap, a copy would double the peak)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"unknown chunk compression {chunk.compression!r}")
    if len(data) > cap:
        raise bomb(f"more than {cap / _MIB:.1f} MiB (its header says {chunk.uncompressed_size} bytes)")
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"chunk inflates to {len(data)} bytes, not {chunk.uncompressed_size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return data


def _chunk_records(chunk: Chunk, limits: BagLimits, where: str) -> list:
    data = _inflate(chunk, limits, where)
    return breakup_chunk(replace(chunk, compression="", data=data, uncompressed_crc=0))


def _log_time(message: Message) -> int:
    return message.log_time


def _chunk_messages(data: bytes | bytearray, wanted: set[int]) -> list[Message]:
    """The message records of the channels ``wanted`` in a decompressed chunk, in file order,
    read from the MCAP record framing (opcode, length; a message: channel id, sequence, log
    and publish time, data): the other records are skipped, not parsed. ValueError when a
    record runs past the chunk's end."""
    unpack = struct.unpack_from
    view = memoryview(data)
    end = len(data)
    pos = 0
    out = []
    while pos < end:
        if pos + 9 > end:
            raise ValueError("a record header past the chunk's end")
        opcode = data[pos]
        (length,) = unpack("<Q", data, pos + 1)
        body = pos + 9
        if length > end - body:
            raise ValueError("a record past the chunk's end")
        if opcode == 0x05:
            if length < 22:
                raise ValueError("a message record shorter than its header")
            channel_id, sequence, log_time, publish_time = unpack("<HIQQ", data, body)
            if channel_id in wanted:
                out.append(
                    Message(
                        channel_id=channel_id,
                        sequence=sequence,
                        log_time=log_time,
                        publish_time=publish_time,
                        data=bytes(view[body + 22 : body + length]),
                    )
                )
        pos = body + length
    return out


def _take_chunk(out: _Scan, chunk: Chunk) -> None:
    try:
        inner = _chunk_records(chunk, out.limits, f"'{out.path}'")
    except BagError:
        raise
    except _READ_ERRORS + (Exception,):  # corrupt compressed data or CRC mismatch
        out.bad_chunks += 1
        return
    if chunk.compression:
        out.compression.add(chunk.compression)
    for item in inner:
        _take(out, item)


def _scan(path: Path, limits: BagLimits) -> _Scan:
    """Read the file record by record from the start, up to the footer or the first damage."""
    out = _Scan(limits=limits, path=path)
    size = path.stat().st_size
    with open(path, "rb") as stream:
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=False, record_size_limit=max(size, 1))
        last_good = len(_MAGIC)
        in_summary = False  # after DataEnd: the summary repeats schemas and channels; a scan
        try:  # runs when the summary is not trusted, so it takes the data's
            for record in reader.records:
                if isinstance(record, Chunk):
                    _take_chunk(out, record)
                elif isinstance(record, Footer):
                    out.complete = True
                elif isinstance(record, DataEnd):
                    in_summary = True
                elif not in_summary:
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


def _scan_indexed(path: Path, summary, limits: BagLimits) -> _Scan:
    """Read every chunk, metadata and attachment record the summary points to, skipping
    the damaged ones (the summary itself is intact)."""
    from mcap.data_stream import ReadDataStream

    out = _Scan(complete=True, limits=limits, path=path)
    out.schemas.update(summary.schemas)
    out.channels.update(summary.channels)
    with open(path, "rb") as stream:
        seen = set()
        for index in summary.chunk_indexes:
            if index.chunk_start_offset in seen:
                continue  # a duplicated index entry: the chunk once
            seen.add(index.chunk_start_offset)
            try:
                stream.seek(index.chunk_start_offset + 1 + 8)
                chunk = Chunk.read(ReadDataStream(stream))
            except _READ_ERRORS:
                out.bad_chunks += 1
                continue
            _take_chunk(out, chunk)
    _read_indexed_records(path, summary, out)
    return out


def _read_indexed_records(path: Path, summary, out: _Scan) -> None:
    """The metadata and attachment records the summary's indexes point to (a damaged one
    is counted in ``out.bad_records``)."""
    from mcap.data_stream import ReadDataStream

    with open(path, "rb") as stream:
        for kind, opcode, indexes in (
            (Metadata, 0x0C, summary.metadata_indexes),
            (Attachment, 0x09, summary.attachment_indexes),
        ):
            for index in indexes:
                try:
                    stream.seek(index.offset)
                    if stream.read(1) != bytes([opcode]):
                        raise ValueError("not the record its index names")
                    stream.seek(index.offset + 1 + 8)
                    _take(out, kind.read(ReadDataStream(stream)))
                except _READ_ERRORS:
                    out.bad_records += 1


def _header_library(path: Path) -> str:
    from mcap.data_stream import ReadDataStream
    from mcap.records import Header

    with open(path, "rb") as stream:
        stream.seek(len(_MAGIC))
        if stream.read(1) != b"\x01":
            return ""
        stream.read(8)
        return Header.read(ReadDataStream(stream)).library


def _summary_of(path: Path, size: int):
    """The summary section, read with the mcap library's records but not its reader: that
    one breaks up a chunk found in the summary (no summary holds one; a hostile file may),
    decompressing it without bound. None when the file has no (usable) summary."""
    from mcap.records import AttachmentIndex, ChunkIndex, MetadataIndex, Statistics
    from mcap.summary import Summary

    footer_size = 1 + 8 + 8 + 8 + 4
    with open(path, "rb") as stream:
        if size < 2 * len(_MAGIC) + footer_size:
            return None
        stream.seek(size - len(_MAGIC) - footer_size)
        footer = stream.read(footer_size)
        if footer[0] != 0x02 or stream.read(len(_MAGIC)) != _MAGIC:
            return None
        (summary_start,) = struct.unpack_from("<Q", footer, 9)
        if summary_start == 0 or summary_start > size - len(_MAGIC) - footer_size:
            return None
        stream.seek(summary_start)
        summary = Summary()
        reader = StreamReader(stream, skip_magic=True, emit_chunks=True, record_size_limit=size)
        for record in reader.records:
            if isinstance(record, Statistics):
                summary.statistics = record
            elif isinstance(record, Schema):
                summary.schemas[record.id] = record
            elif isinstance(record, Channel):
                summary.channels[record.id] = record
            elif isinstance(record, AttachmentIndex):
                summary.attachment_indexes.append(record)
            elif isinstance(record, ChunkIndex):
                summary.chunk_indexes.append(record)
            elif isinstance(record, MetadataIndex):
                summary.metadata_indexes.append(record)
            elif isinstance(record, (Chunk, Message)):
                return None
            elif isinstance(record, Footer):
                break
    return summary


def _load_metadata_yaml(path: Path) -> dict[str, Any]:
    try:
        if path.stat().st_size > bounded_yaml.MAX_TEXT_BYTES:
            raise BagError(
                f"'{path}' is {path.stat().st_size >> 20} MiB, more than a "
                f"metadata.yaml can be ({bounded_yaml.MAX_TEXT_BYTES >> 20} MiB); "
                f"'ucika bag repair {path.parent}' rewrites it from the .mcap"
            )
        tree = bounded_yaml.load(path.read_text())
    except OSError as err:
        raise BagError(f"cannot read '{path}': {err.strerror or err}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise BagError(
            f"'{path}' is not valid YAML ({first}); "
            f"'ucika bag repair {path.parent}' rewrites it from the .mcap"
        ) from None
    info = tree.get("rosbag2_bagfile_information") if isinstance(tree, dict) else None
    if not isinstance(info, dict):
        raise BagError(
            f"'{path}' has no 'rosbag2_bagfile_information' mapping; "
            f"'ucika bag repair {path.parent}' rewrites it from the .mcap"
        )
    return info


def _yaml_qos(text: str) -> Any:
    try:
        return bounded_yaml.load(text) if text else []
    except yaml.YAMLError:
        return text


class _File:
    """One MCAP file of a bag: its contents from the summary, or from a scan."""

    def __init__(self, path: Path, force_scan: bool = False, limits: BagLimits | None = None):
        self.path = path
        self.limits = limits or BagLimits.from_environment()
        self.notes: list[str] = []
        self.damage: list[str] = []  # what the summary's chunk indexes and the chunks disagree on
        try:
            size = path.stat().st_size
            with open(path, "rb") as stream:
                head = stream.read(len(_MAGIC))
        except OSError as err:
            raise BagError(f"cannot read '{path}': {err.strerror or err}") from None
        self.size = size
        if size == 0:
            raise BagError(f"'{path}' is empty (0 bytes): not an MCAP file")
        if head != _MAGIC[: len(head)] or len(head) < len(_MAGIC):
            raise BagError(f"'{path}' is not an MCAP file (it does not start with the MCAP magic)")
        self.scan: _Scan | None = None
        self.summary = None
        self.compression: set[str] = set()
        self.header_library = ""
        summary = self._read_summary()
        if (
            summary is not None
            and not force_scan
            and (summary.chunk_indexes or not summary.statistics.message_count)
        ):
            self._use_summary(summary)
        else:
            self._do_scan(summary, forced=force_scan)

    def _read_summary(self):
        try:
            self.header_library = _header_library(self.path)
            summary = _summary_of(self.path, self.size)
        except Exception:  # a cut or damaged end of file: fall back to the scan
            return None
        if summary is None or summary.statistics is None:
            return None
        if not self._summary_crc_ok():
            self.notes.append(
                f"'{self.path.name}': its summary fails its CRC check and is not used; read record by record"
            )
            return None
        return summary

    def _summary_crc_ok(self) -> bool:
        """The footer's summary CRC (0: not written) over the summary section, as the MCAP
        spec defines it: from the summary start to the footer's summary_offset_start."""
        footer_size = 1 + 8 + 8 + 8 + 4
        end = self.size - len(_MAGIC) - 4
        with open(self.path, "rb") as stream:
            stream.seek(self.size - len(_MAGIC) - footer_size)
            footer = stream.read(footer_size)
            (summary_start,) = struct.unpack_from("<Q", footer, 9)
            (expected,) = struct.unpack_from("<I", footer, 25)
            if expected == 0:
                return True
            if not 0 < summary_start <= end:
                return False
            stream.seek(summary_start)
            crc, left = 0, end - summary_start
            while left > 0:
                block = stream.read(min(left, _MIB))
                if not block:
                    return False
                crc = zlib.crc32(block, crc)
                left -= len(block)
        return crc == expected

    def _check_chunk_indexes(self, summary) -> None:
        """Each chunk index against the chunk header it points to, and the indexes against
        the statistics: what a zeroed header, a lost or a repeated index entry shows."""
        stats = summary.statistics
        indexes = summary.chunk_indexes
        offsets = [c.chunk_start_offset for c in indexes]
        if len(set(offsets)) != len(offsets):
            self.damage.append(f"{len(offsets) - len(set(offsets))} chunk index(es) repeated")
        if stats.chunk_count != len(indexes):
            self.damage.append(
                f"the statistics count {stats.chunk_count} chunks, the summary indexes {len(indexes)}"
            )
        with open(self.path, "rb") as stream:
            for index in indexes:
                where = f"the chunk at byte {index.chunk_start_offset}"
                if index.chunk_start_offset + 41 > self.size:  # (2**64 - 1: seek would raise)
                    self.damage.append(f"{where} is beyond the end of the file")
                    continue
                if index.uncompressed_size > self.limits.chunk_cap(index.compressed_size):
                    raise BagError(
                        f"'{self.path}': {where} inflates to "
                        f"{index.uncompressed_size / _MIB:.1f} MiB, more than the "
                        f"{self.limits.max_chunk_bytes / _MIB:g} MiB or "
                        f"{self.limits.max_inflation}x its compressed size accepted "
                        f"(raise the limits with --max-chunk-mib N / --max-inflation N)"
                    )
                stream.seek(index.chunk_start_offset)
                head = stream.read(1 + 8 + 8 + 8 + 8 + 4 + 4)
                if len(head) < 41:
                    self.damage.append(f"{where} is beyond the end of the file")
                    continue
                opcode, length, start, end, usize, _crc, clen = struct.unpack("<BQQQQII", head)
                compression = stream.read(clen if clen < 64 else 0)
                if (
                    opcode != 0x06
                    or length + 9 != index.chunk_length
                    or start != index.message_start_time
                    or end != index.message_end_time
                    or usize != index.uncompressed_size
                    or compression != index.compression.encode()
                ):
                    self.damage.append(f"{where} does not match its index (damaged header)")
        if self.damage:
            self.notes.append(
                f"'{self.path.name}' is damaged: {'; '.join(self.damage[:3])}; the "
                f"counts shown are the summary's, reading the messages is an error; "
                f"'ucika bag repair' keeps the readable chunks"
            )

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
        self._check_chunk_indexes(summary)
        extra = _Scan(complete=True, limits=self.limits, path=self.path)
        _read_indexed_records(self.path, summary, extra)
        self.metadata, self.attachments = extra.metadata, extra.attachments
        if extra.bad_records:
            self.notes.append(
                f"'{self.path.name}': {extra.bad_records} metadata or attachment "
                f"record(s) are damaged and were skipped"
            )

    def _do_scan(self, summary, forced: bool = False) -> None:
        if summary is not None and summary.chunk_indexes:
            scan = _scan_indexed(self.path, summary, self.limits)
            if scan.bad_chunks:  # a damaged index may hide a good chunk: read the records too
                linear = _scan(self.path, self.limits)
                if len(linear.messages) > len(scan.messages):
                    scan = linear
        else:  # no summary, or an unchunked file (rosbag2's "fastwrite" preset)
            scan = _scan(self.path, self.limits)
        self.scan = scan
        total = len(scan.messages)
        # A message whose channel record was lost (in a damaged chunk) cannot be read.
        scan.messages = [m for m in scan.messages if m.channel_id in scan.channels]
        orphans = total - len(scan.messages)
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
        if orphans:
            skipped += (
                f", dropped {orphans} message(s) whose channel was defined in a damaged "
                f"part (they cannot be decoded)"
            )
        if not scan.complete and scan.stopped_at:
            self.notes.append(
                f"'{self.path.name}' is damaged at {scan.stopped_at}: its summary "
                f"is missing; recovered {n} messages before the damage{skipped}"
            )
        elif not scan.complete:
            self.notes.append(
                f"'{self.path.name}' is cut short or was not closed: its summary "
                f"is missing; recovered {n} messages{skipped}"
            )
        elif skipped:
            self.notes.append(f"'{self.path.name}' is damaged: recovered {n} messages{skipped}")
        elif not forced and not self.notes and summary is None:
            self.notes.append(
                f"'{self.path.name}' has an unreadable summary; read it record by record ({n} messages)"
            )

    @property
    def recovered(self) -> bool:
        return self.summary is None

    def type_of(self, channel_id: int) -> str:
        channel = self.channels.get(channel_id)
        schema = self.schemas.get(channel.schema_id) if channel is not None else None
        return schema.name if schema is not None else ""

    def _damaged(self, what: str) -> BagError:
        return BagError(f"'{self.path}' is damaged ({what}); 'ucika bag repair' keeps the readable chunks")

    def iter_raw(self, topics: set[str] | None) -> Iterator[tuple[Channel, Message]]:
        if self.summary is None:
            assert self.scan is not None
            for msg in self.scan.messages:
                channel = self.channels.get(msg.channel_id)
                if channel is None or (topics is not None and channel.topic not in topics):
                    continue
                yield channel, msg
            return
        if self.damage:
            raise self._damaged(self.damage[0])
        yield from self._iter_chunks(topics)

    def _iter_chunks(self, topics: set[str] | None) -> Iterator[tuple[Channel, Message]]:
        """Messages in log-time order, chunk by chunk through the summary's chunk indexes
        (only the chunks that overlap in time are held at once), every chunk decompressed
        within the limits and its CRC checked, and the count checked against the statistics."""
        import heapq

        from mcap.data_stream import ReadDataStream

        wanted = {cid for cid, ch in self.channels.items() if topics is None or ch.topic in topics}
        if self.message_count > self.limits.max_messages:
            raise self.limits.too_many(self.path)
        chunks = sorted(
            self.summary.chunk_indexes, key=lambda c: (c.message_start_time, c.chunk_start_offset)
        )
        heap: list = []
        order = 0
        seen: dict[int, int] = {}
        i = 0
        with open(self.path, "rb") as stream:
            while i < len(chunks) or heap:
                if i < len(chunks) and (not heap or chunks[i].message_start_time <= heap[0][0]):
                    index = chunks[i]
                    i += 1
                    where = f"the chunk at byte {index.chunk_start_offset}"
                    try:
                        stream.seek(index.chunk_start_offset + 1 + 8)
                        chunk = Chunk.read(ReadDataStream(stream))
                        records = _chunk_messages(_inflate(chunk, self.limits, f"'{self.path}'"), wanted)
                    except BagError:
                        raise
                    except Exception as err:
                        text = str(err).splitlines()[0] if str(err) else "unreadable"
                        raise self._damaged(f"{where}: {type(err).__name__}: {text}") from None
                    if not heap and not (
                        i < len(chunks) and chunks[i].message_start_time <= index.message_end_time
                    ):
                        # nothing else overlaps this chunk: its messages in order, no heap
                        records.sort(key=_log_time)
                        for record in records:
                            order += 1
                            seen[record.channel_id] = seen.get(record.channel_id, 0) + 1
                            yield self.channels[record.channel_id], record
                        if order > self.limits.max_messages:
                            raise self.limits.too_many(self.path)
                        continue
                    for record in records:
                        heapq.heappush(heap, (record.log_time, order, record))
                        order += 1
                        if order > self.limits.max_messages:
                            raise self.limits.too_many(self.path)
                    continue
                _, _, msg = heapq.heappop(heap)
                seen[msg.channel_id] = seen.get(msg.channel_id, 0) + 1
                yield self.channels[msg.channel_id], msg
        if self.counts:  # per-channel counts (optional in MCAP's statistics)
            for cid in wanted:
                if seen.get(cid, 0) != self.counts.get(cid, 0):
                    raise self._damaged(
                        f"topic {_short(self.channels[cid].topic)}: the summary counts "
                        f"{self.counts.get(cid, 0)} messages, the chunks hold {seen.get(cid, 0)}"
                    )
        elif topics is None and sum(seen.values()) != self.message_count:
            raise self._damaged(
                f"the summary counts {self.message_count} messages, the chunks hold {sum(seen.values())}"
            )


class Bag:
    """An opened bag. Build with :func:`open_bag`."""

    def __init__(self, path: Path, files: list[_File], metadata: dict[str, Any] | None, notes: list[str]):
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
                        definition=schema.data.decode(errors="replace") if schema is not None else "",
                    )
                    self.topics[channel.topic] = info
                info.message_count += f.counts.get(cid, 0)
        if meta_topics:  # metadata.yaml's order, as ros2 bag info shows them
            order = {name: i for i, name in enumerate(meta_topics)}
            self.topics = dict(sorted(self.topics.items(), key=lambda kv: order.get(kv[0], len(order))))
        if metadata is not None:
            listed = metadata.get("message_count")
            if isinstance(listed, int) and listed != self.message_count:
                self.notes.append(
                    f"metadata.yaml lists {listed} messages but the MCAP data holds "
                    f"{self.message_count}; 'ucika bag repair {path}' rewrites it"
                )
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
            parts.append(
                f"rosbag2: {self.metadata.get('compression_format')} "
                f"({self.metadata.get('compression_mode')})"
            )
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

                return parameters_from_params_tree(bounded_yaml.load(text)).to_flat()
            except Exception:
                pass
        for f in self.files:
            for record in f.metadata:
                if record.name == PARAMETERS_METADATA:
                    return {k: _parse_scalar(v) for k, v in record.metadata.items()}
        return {
            k[len(CUSTOM_DATA_PREFIX) :]: _parse_scalar(v)
            for k, v in self.custom_data.items()
            if k.startswith(CUSTOM_DATA_PREFIX)
        }

    @property
    def parameters_profile(self) -> str | None:
        """The profile (config/profiles/<name>.yaml) the run's parameter set was built on: the
        ``profile`` line of the attachment, else ``custom_data``
        ``ucika_ros.parameters_profile``; None if the bag names none or not a shipped one."""
        from ucika_ros.bag.writer import PARAMETERS_PROFILE
        from ucika_ros.model.parameters import PROFILE_NAMES, PROFILE_PARAMETER

        text = self.parameters_yaml
        if text:
            try:
                tree = bounded_yaml.load(text)
                named = tree["/**"]["ros__parameters"].get(PROFILE_PARAMETER)
            except Exception:  # not our params file: try custom_data
                named = None
            if isinstance(named, str) and named in PROFILE_NAMES:
                return named
        named = self.custom_data.get(PARAMETERS_PROFILE)
        return named if named in PROFILE_NAMES else None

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
            raise BagError(f"bag '{self.path}' has no topic {_short(name)} (topics: {known})")
        return info

    def refuse_as_output(self, out: str | Path) -> None:
        """A BagError when ``out`` is one of the bag's own files (its .mcap, metadata.yaml)."""
        target = Path(out)
        inputs = [f.path for f in self.files]
        if self.path.is_dir():
            inputs.append(self.path / "metadata.yaml")
        for existing in inputs:
            try:
                same = target.exists() and existing.exists() and os.path.samefile(target, existing)
            except OSError:
                same = False
            if same or target.resolve() == existing.resolve():
                raise BagError(
                    f"'{target}' is an input of bag '{self.path}'; writing there "
                    f"would destroy it: choose another output file"
                )

    # -- messages -------------------------------------------------------------------------
    def messages(self, topics: Iterable[str] | str | None = None) -> Iterator[BagMessage]:
        """Raw messages in log-time order (per file), optionally of some topics only."""
        wanted = None
        if topics is not None:
            topics = [topics] if isinstance(topics, str) else list(topics)
            wanted = {self.topic(t).name for t in topics}
        for f in self.files:
            types: dict[int, str] = {}  # channel id -> type name, looked up once per channel
            for channel, msg in f.iter_raw(wanted):
                type_name = types.get(channel.id)
                if type_name is None:
                    type_name = types[channel.id] = f.type_of(channel.id) or self.topics[channel.topic].type
                yield BagMessage(channel.topic, type_name, msg.data, msg.log_time, msg.publish_time)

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
                raise BagError(
                    f"topic '{info.name}': cannot decode type '{info.type}': the bag "
                    f"stores no ros2msg definition and {err}"
                ) from None
            definition = installed.definition
        import contextlib
        import io

        try:
            with contextlib.redirect_stderr(io.StringIO()):  # its parser prints on errors
                types = generate_dynamic(info.type, definition)
            decoder = types[info.type]
        except Exception as err:
            raise BagError(
                f"topic '{info.name}': the stored definition of '{info.type}' "
                f"cannot be parsed ({type(err).__name__}: {err})"
            ) from None
        self._decoders[key] = decoder
        return decoder

    def decoded(self, topics: Iterable[str] | str | None = None) -> Iterator[tuple[BagMessage, Any]]:
        """(raw message, decoded message) pairs in the bag's order; decoding failures are
        BagErrors. The messages are ``mcap_ros2``'s objects (attribute access, field order
        kept, ``==`` by value). A topic's messages of its first message's layout (the usual
        case: the same strings and sequence lengths throughout) are decoded a block at a
        time by ``columns.FixedLayout`` (one numpy view per field) and built by a
        constructor made for that layout (columns.MessageBuilder): the same objects, as fast
        as the bytes can be read; any other message by ``mcap_ros2``'s decoder."""
        import itertools

        decoders: dict[str, Any] = {}
        builders: dict[str, Any] = {}
        stream = self.messages(topics)
        while True:
            block = list(itertools.islice(stream, _DECODE_BLOCK))
            if not block:
                return
            out: list[Any] = [None] * len(block)
            by_topic: dict[str, list[int]] = {}
            for i, raw in enumerate(block):
                by_topic.setdefault(raw.topic, []).append(i)
            for topic, where in by_topic.items():
                decode = decoders.get(topic)
                if decode is None:
                    try:
                        decode = self.decoder(topic)
                    except BagError as err:  # no usable definition: raised at its first message
                        decode = err
                    decoders[topic] = decode
                if isinstance(decode, BagError):
                    for i in where:
                        out[i] = _Undecodable(decode)
                    continue
                if topic not in builders:
                    first = block[where[0]]
                    out[where[0]] = msg = _decode_one(decode, first)
                    builders[topic] = (
                        None
                        if isinstance(msg, _Undecodable)
                        else _builder_for(self.topics[topic], first, msg)
                    )
                builder = builders[topic]
                if builder is not None:
                    built = builder.build([block[i].data for i in where])
                    for i, msg in zip(where, built):
                        if msg is not None and out[i] is None:
                            out[i] = msg
                for i in where:
                    if out[i] is None:
                        out[i] = _decode_one(decode, block[i])
            for raw, msg in zip(block, out):
                if isinstance(msg, _Undecodable):  # raised where it lies: the messages before it are given
                    raise msg.error
                yield raw, msg


#: Messages decoded at once by Bag.decoded (a block's raw bytes are held together).
_DECODE_BLOCK = 1024


class _Undecodable:
    """A message that could not be decoded: its BagError, raised when the reader reaches it."""

    def __init__(self, error: BagError):
        self.error = error


def _decode_one(decode, raw: BagMessage) -> Any:
    try:
        return decode(raw.data)
    except Exception as err:
        return _Undecodable(
            BagError(
                f"a message on '{raw.topic}' at log time {raw.log_time_s:.9f} s "
                f"cannot be decoded as {raw.type} ({type(err).__name__})"
            )
        )


def _builder_for(info: TopicInfo, raw: BagMessage, decoded: Any):
    """A columns.MessageBuilder of the topic's layout, from its first message (None: the
    topic is decoded message by message)."""
    if not info.definition or info.schema_encoding != "ros2msg":
        return None
    from ucika_ros.bag.columns import MessageBuilder, NotFixed

    try:
        return MessageBuilder(info.type, info.definition, raw.data, decoded)
    except (NotFixed, AttributeError, TypeError, ValueError, KeyError, IndexError, SyntaxError):
        return None


def _parse_scalar(text: str) -> Any:
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text) if text.lstrip("-").isdigit() else float(text)
    except ValueError:
        return text


def _file_in_bag(bag: Path, name: Any) -> Path:
    """The bag's file that relative_file_paths names: inside the bag's directory only."""
    text = str(name)
    relative = Path(text)
    if not text or relative.is_absolute() or ".." in relative.parts:
        raise BagError(
            f"bag '{bag}': metadata.yaml lists {_short(text)}, a path outside the bag's "
            f"directory (relative_file_paths must name files in it)"
        )
    # rosbag2 before Humble wrote '<bag dir>/<file>': the file is the bag's own '<file>'.
    candidates = [bag / relative] + ([bag / relative.name] if len(relative.parts) > 1 else [])
    for candidate in candidates:
        try:
            if candidate.is_file():
                if candidate.resolve().parent != bag.resolve():
                    raise BagError(
                        f"bag '{bag}': metadata.yaml lists {_short(text)}, a path "
                        f"outside the bag's directory (a link or a subdirectory)"
                    )
                return candidate
        except OSError as err:
            raise BagError(
                f"bag '{bag}': metadata.yaml lists {_short(text)}, which cannot be "
                f"opened ({err.strerror or err})"
            ) from None
    raise BagError(f"bag '{bag}': metadata.yaml lists {_short(text)}, which is missing")


def _refuse_repeated_files(bag: Path, names: list, paths: list[Path]) -> None:
    """A BagError when relative_file_paths names one file more than once (the same name, or
    two names of one file): its messages would be read as often. rosbag2 lists each file once."""
    keys = []
    for name, path in zip(names, paths):
        try:
            st = path.stat()
        except OSError as err:
            raise BagError(f"bag '{bag}': cannot read {_short(str(name))} ({err.strerror or err})") from None
        keys.append((st.st_dev, st.st_ino))
    if len(set(keys)) == len(keys):
        return
    first = next(k for k in keys if keys.count(k) > 1)
    raise BagError(
        f"bag '{bag}': metadata.yaml's relative_file_paths names the file "
        f"{_short(str(names[keys.index(first)]))} {keys.count(first)} times; each file must be "
        f"listed once (remove the repeats from metadata.yaml)"
    )


def open_bag(
    path: str | Path,
    *,
    force_scan: bool = False,
    limits: BagLimits | None = None,
    salvage_metadata: bool = False,
) -> Bag:
    """Open a bag directory (with or without metadata.yaml) or one ``.mcap`` file.

    ``limits`` bound what a file may inflate to (default: ``BagLimits.from_environment()``).
    With ``salvage_metadata`` (what repair uses), an unreadable metadata.yaml is a note and
    the directory's only ``.mcap`` file is read, as without metadata.yaml.
    """
    p = Path(path)
    limits = limits or BagLimits.from_environment()
    try:
        exists, is_dir = p.exists(), p.is_dir()
    except OSError as err:
        raise BagError(f"cannot open {_short(str(p))}: {err.strerror or err}") from None
    if not exists:
        raise BagError(f"no bag at '{p}': no such file or directory")
    notes: list[str] = []
    metadata = None
    if is_dir:
        meta_path = p / "metadata.yaml"
        if meta_path.is_file():
            try:
                metadata = _load_metadata_yaml(meta_path)
            except BagError as err:
                if not salvage_metadata:
                    raise
                notes.append(f"{err}".split("; 'ucika bag repair")[0] + "; rebuilt from the .mcap")
        if metadata is not None:
            storage = metadata.get("storage_identifier")
            if storage not in ("mcap", None):
                raise BagError(f"bag '{p}' uses storage {_short(str(storage))}; only 'mcap' bags can be read")
            names = metadata.get("relative_file_paths") or []
            if not isinstance(names, list) or not names:
                raise BagError(f"'{meta_path}' lists no files (relative_file_paths)")
            paths = [_file_in_bag(p, name) for name in names]
            _refuse_repeated_files(p, names, paths)
        else:
            mcaps = sorted(q for q in p.glob("*.mcap") if q.is_file())
            if not mcaps:
                raise BagError(f"'{p}' is not a bag: it has no metadata.yaml and no .mcap file")
            if len(mcaps) > 1:
                raise BagError(f"'{p}' has no metadata.yaml and {len(mcaps)} .mcap files; name one of them")
            if not notes:  # (else: metadata.yaml unreadable, salvaged: noted above)
                notes.append(f"'{p}' has no metadata.yaml; reading its only MCAP file '{mcaps[0].name}'")
            paths = [_file_in_bag(p, mcaps[0].name)]  # (a link out of the directory: refused)
    else:
        paths = [p]
    files = [_File(q, force_scan=force_scan, limits=limits) for q in paths]
    if metadata is None:
        # A single file: rosbag2 keeps a copy of metadata.yaml in the 'rosbag2' record.
        for record in files[0].metadata:
            if record.name == "rosbag2" and "serialized_metadata" in record.metadata:
                try:
                    loaded = bounded_yaml.load(record.metadata["serialized_metadata"])
                    if isinstance(loaded, dict):
                        metadata = loaded
                except yaml.YAMLError:
                    pass
        if metadata is not None:
            metadata = dict(metadata)
            metadata.pop("message_count", None)  # a copy: do not report it as a mismatch
    return Bag(p, files, metadata, notes)


def _free_name(path: Path) -> Path:
    bak = path.with_name(path.name + ".bak")
    n = 1
    while bak.exists() or bak.is_symlink():
        bak = path.with_name(f"{path.name}.bak{n}")
        n += 1
    return bak


def _replace_in_place(src: Path, staged: Path, mcap_name: str) -> list[Path]:
    """Put the files of ``staged`` (a directory inside ``src``) in place of the bag's. Each old
    file is first kept as ``*.bak`` (a hard link, else a copy: the old name stays until its
    replacement is renamed over it), then the new file is renamed over it (``os.replace``,
    atomic): at every moment the bag has its .mcap. If any step fails, the files already
    replaced get their old contents back and the .bak files made are removed: the bag is as
    it was, and the failure is a BagError."""
    import shutil

    new_names = sorted(p.name for p in staged.iterdir())
    order = [mcap_name] + sorted(set(new_names) - {mcap_name, "metadata.yaml"}) + ["metadata.yaml"]
    order = [name for name in order if name in new_names]
    kept: list[tuple[Path, Path | None]] = []  # (file in the bag, its .bak or None if it was new)
    replaced: list[tuple[Path, Path | None]] = []
    try:
        for name in order:
            old = src / name
            bak = None
            if old.exists() or old.is_symlink():
                bak = _free_name(old)
                try:
                    os.link(old, bak, follow_symlinks=False)
                except OSError:
                    shutil.copy2(old, bak, follow_symlinks=False)
            kept.append((old, bak))
        for (old, bak), name in zip(kept, order):
            os.replace(staged / name, old)
            replaced.append((old, bak))
    except OSError as err:
        problems = []
        for old, bak in reversed(replaced):
            try:
                if bak is not None:
                    os.replace(bak, old)
                else:
                    old.unlink()
            except OSError as undo:
                problems.append(f"'{old}' (its old contents are in '{bak}': {undo.strerror or undo})")
        for old, bak in kept[len(replaced) :]:
            if bak is not None:
                try:
                    bak.unlink()
                except OSError:
                    pass
        if problems:
            raise BagError(
                f"repair of '{src}' failed ({err.strerror or err}) and could not restore "
                + "; ".join(problems)
            ) from None
        raise BagError(
            f"repair of '{src}' failed while replacing its files ({err.strerror or err}); "
            f"the bag was left as it was"
        ) from None
    return [bak for _, bak in kept if bak is not None]


@dataclass
class RepairReport:
    output: Path
    messages: int
    topics: int
    notes: list[str]
    backup: list[Path]


def repair(
    path: str | Path, output: str | Path | None = None, limits: BagLimits | None = None
) -> RepairReport:
    """Rebuild a bag from what can be read of its MCAP data.

    The readable messages (every complete chunk, damaged chunks skipped), schemas, channels,
    attachments and metadata records are copied into a new, complete MCAP file (summary,
    indexes) and metadata.yaml is written anew, from the MCAP file alone when the old one is
    unreadable. With ``output`` the result is a new bag directory; without, a bag directory
    is repaired in place and a lone ``.mcap`` file becomes the bag directory
    ``<stem>_repaired``. Nothing is ever lost: in place, the new files are staged in the
    bag's directory and each replaces its old file by one rename, the old kept as ``*.bak``
    (:func:`_replace_in_place`); a failed repair leaves the bag as it was. A directory that
    is not writable is refused before anything is read.
    """
    import shutil

    from ucika_ros.bag.writer import CUSTOM_DATA_PREFIX, PARAMETERS_METADATA, BagWriter

    src = Path(path)
    in_place = output is None and src.is_dir()
    if in_place and not os.access(src, os.W_OK | os.X_OK):
        raise BagError(
            f"cannot repair '{src}' in place: the directory is not writable; "
            f"write the repaired bag elsewhere with --output DIR"
        )
    bag = open_bag(src, force_scan=True, limits=limits, salvage_metadata=True)
    if len(bag.files) != 1:
        raise BagError(f"bag '{src}' has {len(bag.files)} files; repair handles one")
    f = bag.files[0]
    if output is not None:
        target = Path(output)
    elif in_place:
        # staged inside the bag's own directory: its files then replace the old ones by a
        # rename within one directory (atomic), and the parent need not be writable
        target = src / f".repair-{os.getpid()}"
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
                    channel.topic,
                    schema.name if schema is not None else info.type,
                    schema.encoding if schema is not None else "",
                    schema.data if schema is not None else b"",
                    channel.metadata.get("topic_type_hash", info.type_hash),
                    info.offered_qos_profiles
                    if isinstance(info.offered_qos_profiles, list)
                    else channel.metadata.get("offered_qos_profiles", ""),
                    message_encoding=channel.message_encoding,
                )
            for channel, msg in f.iter_raw(None):
                out.write(channel.topic, out.topics[channel.topic], msg.data, msg.log_time, msg.publish_time)
            count, ntopics = out.message_count, len(out.topics)
    except BagError as err:
        shutil.rmtree(target, ignore_errors=True)
        if target.exists():  # created by someone else meanwhile: not ours to explain
            raise
        reason = getattr(err, "reason", None) or str(err).replace(str(target), "the copy")
        where = "nothing was written" if output is not None else "the bag was left as it was"
        raise BagError(f"repair of '{src}' failed ({reason}); {where}") from None
    except BaseException:  # interrupted, or a reader's surprise: no half-written copy stays
        shutil.rmtree(target, ignore_errors=True)
        raise
    backups: list[Path] = []
    if in_place:
        try:
            backups = _replace_in_place(src, target, f.path.name)
        finally:
            shutil.rmtree(target, ignore_errors=True)
        target = src
    return RepairReport(target, count, ntopics, list(bag.notes), backups)
