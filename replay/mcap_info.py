"""Open and profile an MCAP recording: what is in it, and whether it is whole.

Opening checks what an operator gets wrong most (a missing, empty or non-MCAP file) before the mcap
library sees the bytes. The summary section answers the profile of an indexed file at once; a file
without one (stream-only writers, or a truncated recording whose footer never got written) is read
front to back with CRC checks, which also finds where it breaks.
"""

from __future__ import annotations

import dataclasses
import io
import os
import stat
import struct
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import SeekingReader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Header,
    McapRecord,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from mcap.summary import Summary

from pipeline.errors import SourceError
from replay.mcap_images import is_image_channel
from replay.mcap_video import VIDEO_SCHEMA, video_message

MAGIC = b"\x89MCAP0\r\n"

# What the mcap library (and the zstd/lz4 codecs under it) raise on damaged bytes: a garbled
# length can also overflow a seek or an allocation (OverflowError, MemoryError), a garbled string
# fail to decode (UnicodeDecodeError, a ValueError), a garbled opcode or id miss a table, a
# garbled offset be one the OS refuses to seek to (OSError EINVAL).
PARSE_ERRORS = (
    McapError, ValueError, struct.error, EOFError, RuntimeError, zstandard.ZstdError,
    OverflowError, MemoryError, KeyError, IndexError, OSError,
)  # fmt: skip


class DamagedRecordingError(SourceError):
    """The file cannot be read past `offset`: everything before it was good."""

    def __init__(self, path: Path, offset: int, size: int, reason: str) -> None:
        self.offset, self.size, self.reason = offset, size, reason
        super().__init__(f"{path}: {reason} at byte {offset:,} of {size:,}")


def open_recording(path: str | Path) -> BinaryIO:
    """The file opened for reading, or a SourceError saying why it is no MCAP recording."""
    p = Path(path)
    try:
        st = p.stat()
        if stat.S_ISDIR(st.st_mode):
            raise SourceError(f"{p} is a directory, not an MCAP file")
        size = st.st_size
        f = p.open("rb")
    except FileNotFoundError:
        raise SourceError(f"{p}: no such file") from None
    except OSError as exc:
        raise SourceError(f"cannot read {p}: {exc.strerror}") from None
    if size == 0:
        f.close()
        raise SourceError(f"{p} is empty (0 bytes): not an MCAP recording")
    head = f.read(len(MAGIC))
    if head != MAGIC:
        f.close()
        if MAGIC.startswith(head):
            raise SourceError(f"{p} ends after {size} bytes, inside the MCAP magic")
        raise SourceError(f"{p} is not an MCAP file (it starts with {head!r})")
    f.seek(0)
    return f


def read_summary(f: BinaryIO) -> tuple[Summary | None, str | None]:
    """The summary section, or None with a note when the file has no usable one."""
    f.seek(-len(MAGIC), io.SEEK_END)
    if f.tell() < len(MAGIC) or f.read(len(MAGIC)) != MAGIC:
        return None, "the file has no footer (truncated, or still being written)"
    f.seek(0)
    try:
        summary = SeekingReader(f).get_summary()
    except PARSE_ERRORS as exc:
        return None, f"its summary section is unreadable ({type(exc).__name__}: {exc})"
    finally:
        f.seek(0)
    if summary is None:
        return None, None  # a stream-only file: fine, just read front to back
    return summary, None


@dataclass(frozen=True)
class CorruptChunk:
    """A chunk whose framing is whole but whose content is not: skipped, the rest still read."""

    offset: int
    start_ns: int  # log times the chunk claims to cover
    end_ns: int
    reason: str

    def describe(self, origin_ns: int | None = None) -> str:
        where = f"the chunk at byte {self.offset:,}"
        if origin_ns is not None:
            t0, t1 = ((x - origin_ns) / 1e9 for x in (self.start_ns, self.end_ns))
            where += f" (t={t0:.3f}..{t1:.3f} s)"
        return f"{where} {self.reason} and was skipped"


def stream_records(f: BinaryIO, path: Path) -> Iterator[McapRecord | CorruptChunk]:
    """Every record front to back, CRCs checked; a chunk comes first, then the records inside it.

    A chunk that fails its CRC (or does not decompress) comes out as a CorruptChunk instead and
    reading goes on after it. Damage to the framing itself (truncation, a garbled record header)
    raises DamagedRecordingError at the first bad byte, after yielding everything before it.
    """
    size = os.fstat(f.fileno()).st_size
    f.seek(0)
    good = 0  # end of the last record read whole
    try:
        for record in StreamReader(f, validate_crcs=True, emit_chunks=True).records:
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except PARSE_ERRORS as exc:
                    start, end = record.message_start_time, record.message_end_time
                    yield CorruptChunk(good, start, end, damage_reason(exc))
                else:
                    yield record
                    yield from inner
            else:
                yield record
            good = f.tell()
    except PARSE_ERRORS as exc:
        truncated = isinstance(exc, (EndOfFile, EOFError)) or f.tell() >= size
        reason = (
            "the file ends mid-record (truncated)"
            if truncated
            else f"a record {damage_reason(exc)}"
        )
        raise DamagedRecordingError(path, good, size, reason) from exc


def damage_reason(exc: Exception) -> str:
    """Operator words for what the mcap library (or a codec under it) raised."""
    if isinstance(exc, CRCValidationError):
        what = "chunk" if isinstance(exc.record, Chunk) else "data section"
        return f"fails its CRC check (the {what} is corrupt)"
    if isinstance(exc, zstandard.ZstdError):
        return f"does not decompress ({exc})"
    return f"is unreadable ({type(exc).__name__}: {exc})"


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    schema_name: str
    schema_encoding: str
    message_encoding: str
    message_count: int
    video: bool  # usable as the source of frames
    codec: str = ""  # a video channel's codec (foxglove.CompressedVideo format), from its first


@dataclass
class RecordingInfo:
    """The profile of one recording, as `uavgcs info` shows it."""

    path: Path
    size: int
    profile: str = ""
    library: str = ""
    indexed: bool = False
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    compression: tuple[str, ...] = ()
    chunk_count: int = 0
    channels: list[ChannelInfo] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[str] = field(default_factory=list)
    damage: str | None = None  # where and why reading stopped, for a damaged file
    corrupt_chunks: list[CorruptChunk] = field(default_factory=list)  # skipped, found by a scan
    notes: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9

    @property
    def damaged(self) -> bool:
        return self.damage is not None or bool(self.corrupt_chunks)

    @property
    def video_topics(self) -> list[str]:
        return [c.topic for c in self.channels if c.video]


def inspect_mcap(path: str | Path, validate: bool = False) -> RecordingInfo:
    """Profile a recording; `validate` reads every record and checks every CRC even when indexed."""
    p = Path(path)
    with open_recording(p) as f:
        info = RecordingInfo(path=p, size=os.fstat(f.fileno()).st_size)
        try:
            header = next(StreamReader(f).records)
        except (*PARSE_ERRORS, StopIteration) as exc:
            truncated = isinstance(exc, EOFError | EndOfFile | StopIteration | struct.error)
            info.damage = (
                "the file ends inside its header (truncated)"
                if truncated
                else f"the header {damage_reason(exc)}"
            )
            return info
        if isinstance(header, Header):
            info.profile, info.library = header.profile, header.library
        summary, note = read_summary(f)
        if note:
            info.notes.append(note)
        info.indexed = summary is not None and bool(summary.chunk_indexes)
        # an unindexed file is read front to back (as a replay reads it), so damage shows here
        if summary is not None and info.indexed and summary.statistics is not None and not validate:
            _from_summary(info, summary, SeekingReader(f))
        else:
            _from_scan(info, f, p)
    return info


def _from_summary(info: RecordingInfo, summary: Summary, reader: SeekingReader) -> None:
    stats = summary.statistics
    assert stats is not None
    info.message_count = stats.message_count
    if stats.message_count:
        info.start_ns, info.end_ns = stats.message_start_time, stats.message_end_time
    info.chunk_count = stats.chunk_count
    info.compression = tuple(sorted({c.compression or "none" for c in summary.chunk_indexes}))
    info.channels = [
        _channel_info(ch, summary.schemas.get(ch.schema_id), stats.channel_message_counts)
        for ch in sorted(summary.channels.values(), key=lambda c: c.id)
    ]
    firsts: dict[int, bytes] = {}
    for c in info.channels:
        if c.schema_name == VIDEO_SCHEMA and c.message_count:
            try:
                for _, _, msg in reader.iter_messages(topics=[c.topic]):
                    firsts[c.id] = msg.data
                    break
            except PARSE_ERRORS as exc:
                info.notes.append(f"the first message of {c.topic} is unreadable ({exc})")
    _add_codecs(info, summary.schemas, summary.channels, firsts)
    info.attachments = [a.name for a in summary.attachment_indexes]
    try:
        info.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except PARSE_ERRORS as exc:
        info.notes.append(f"metadata records are unreadable ({exc})")
    unindexed = stats.metadata_count - len(summary.metadata_indexes)
    if unindexed > 0:
        info.notes.append(f"{unindexed} metadata record(s) are not indexed (--validate reads them)")


def _from_scan(info: RecordingInfo, f: BinaryIO, path: Path) -> None:
    """Count everything by reading the file once, front to back, in bounded memory."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    counts: Counter[int] = Counter()
    firsts: dict[int, bytes] = {}
    compression: set[str] = set()
    try:
        for record in stream_records(f, path):
            if isinstance(record, CorruptChunk):
                info.corrupt_chunks.append(record)
                info.chunk_count += 1
            elif isinstance(record, Chunk):
                info.chunk_count += 1
                compression.add(record.compression or "none")
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                counts[record.channel_id] += 1
                if record.channel_id not in firsts:  # a video channel's codec is in its messages
                    firsts[record.channel_id] = record.data
                t = record.log_time
                info.start_ns = t if info.start_ns is None else min(info.start_ns, t)
                info.end_ns = t if info.end_ns is None else max(info.end_ns, t)
            elif isinstance(record, Metadata):
                info.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Attachment):
                info.attachments.append(record.name)
    except DamagedRecordingError as exc:
        info.damage = f"{exc.reason} at byte {exc.offset:,} of {exc.size:,}"
    info.message_count = sum(counts.values())
    info.compression = tuple(sorted(compression))
    info.channels = [
        _channel_info(ch, schemas.get(ch.schema_id), counts)
        for ch in sorted(channels.values(), key=lambda c: c.id)
    ]
    _add_codecs(info, schemas, channels, firsts)


def _add_codecs(
    info: RecordingInfo,
    schemas: dict[int, Schema],
    channels: dict[int, Channel],
    firsts: dict[int, bytes],
) -> None:
    """Each video channel's codec, from the `format` of its first message."""
    for k, c in enumerate(info.channels):
        if c.schema_name == VIDEO_SCHEMA and c.id in firsts:
            channel = channels[c.id]
            fmt, _ = video_message(schemas.get(channel.schema_id), channel, firsts[c.id])
            info.channels[k] = dataclasses.replace(c, codec=fmt or "unreadable")


def _channel_info(ch: Channel, schema: Schema | None, counts: dict[int, int]) -> ChannelInfo:
    return ChannelInfo(
        id=ch.id,
        topic=ch.topic,
        schema_name=schema.name if schema else "",
        schema_encoding=schema.encoding if schema else "",
        message_encoding=ch.message_encoding,
        message_count=int(counts.get(ch.id, 0)),
        video=is_image_channel(schema, ch),
    )
