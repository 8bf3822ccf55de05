"""Frames from an MCAP recording: the replay's stand-in for a live camera.

Messages stream in log-time order with bounded memory. An indexed file is read chunk by chunk
through its index (the mcap library merges overlapping chunks by log time); a file without an
index, or a truncated one, is read front to back through a small reorder window, so mildly
out-of-order messages are sorted and ones later than the window are dropped and counted. Damage
(truncation, a chunk failing its CRC) ends the stream where it starts, with what preceded it
delivered and `report.damage` saying where it broke.

Each frame carries the georeference in force (the recording's own channel, else the caller's
metres-per-pixel and home, else 1 m per pixel with a note) and the ground truth logged at the
frame's own log time, when the recording has it.
"""

from __future__ import annotations

import heapq
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import CRCValidationError
from mcap.summary import Summary

from pipeline.errors import ConfigError, SourceError
from pipeline.types import Frame, Georeference, HomePoint, TruthTarget
from replay.mcap_channels import (
    GEOREF_TOPIC,
    METADATA_NAME,
    TRUTH_TOPIC,
    georef_from_json,
    truth_from_json,
)
from replay.mcap_images import FRAME_SCHEMAS, ImageDecodeError, ImageDecoder
from replay.mcap_info import (
    PARSE_ERRORS,
    CorruptChunk,
    DamagedRecordingError,
    RecordingInfo,
    damage_reason,
    inspect_mcap,
    open_recording,
    read_summary,
    stream_records,
)
from replay.mcap_video import (
    VIDEO_FORMATS,
    VIDEO_SCHEMA,
    VideoChannelDecoder,
    is_keyframe,
    video_message,
)
from replay.seek_point import SeekPoint
from replay.source_report import SourceReport

REORDER_MESSAGES = 64  # how far back in a stream a late message may still be sorted in
REORDER_BYTES = 32 * 2**20  # and at most this much payload held for it
_DECODABLE = ("protobuf", "json", "cdr")

# (log_time, schema, channel, payload) in log-time order
_Message = tuple[int, Schema | None, Channel, bytes]


class McapFrameSource(SeekPoint):
    """Iterate it for `Frame`s; `seek(seconds)` sets where the next pass starts.

    Frames come as fast as they decode; pacing them to the wall clock is the mission loop's job
    (`pipeline.mission.run_mission(time_scale=...)`). Frame timestamps are seconds since the
    recording's first message, whatever the seek point.
    """

    what = "recording"

    def __init__(
        self,
        path: str | Path,
        *,
        topic: str | None = None,
        metres_per_pixel: float | None = None,
        home: HomePoint | None = None,
        start: float = 0.0,
    ) -> None:
        if metres_per_pixel is not None and not (
            math.isfinite(metres_per_pixel) and metres_per_pixel > 0
        ):
            raise ConfigError(f"metres per pixel must be positive, got {metres_per_pixel}")
        self.path = Path(path)
        self.info: RecordingInfo = inspect_mcap(self.path)
        self.topic = topic = choose_image_topic(self.info, topic)
        self._mpp = metres_per_pixel
        self._home = home
        topics = {c.topic for c in self.info.channels}
        self.has_georef = GEOREF_TOPIC in topics
        self.has_truth = TRUTH_TOPIC in topics
        chosen = next(c for c in self.info.channels if c.topic == topic)
        self.frame_count = chosen.message_count
        self.is_video = chosen.schema_name == VIDEO_SCHEMA
        self.duration_s = self.info.duration_s
        # frame times count from the first message of any channel (the profile knows it)
        self.origin_ns: int = self.info.start_ns or 0
        self.report = SourceReport()
        self.seek(start)

    @property
    def metadata(self) -> dict[str, str]:
        """The project's own metadata record of the recording (scenario, seed, ...)."""
        return self.info.metadata.get(METADATA_NAME, {})

    @property
    def georef_source(self) -> str:
        if self.has_georef:
            return "recording"
        return "options" if self._mpp is not None else "default (1 m per pixel)"

    def __iter__(self) -> Iterator[Frame]:
        self.report = SourceReport()
        if self.has_georef and self._mpp is not None:
            self.report.note("the recording's georeference is used; metres per pixel is ignored")
        try:
            with open_recording(self.path) as f:
                summary, note = read_summary(f)
                if note:
                    self.report.note(f"{note}: reading it front to back")
                if summary is not None and summary.chunk_indexes:
                    yield from self._frames(self._indexed(f, summary))
                else:
                    yield from self._frames(self._streamed(f))
        finally:  # also when the consumer stops early: the counts so far get their notes
            self._summarise()

    def _summarise(self) -> None:
        for chunk in self.report.corrupt_chunks:
            self.report.note(chunk.describe(self.origin_ns))
        if self.report.undecodable:
            self.report.note(f"{self.report.undecodable} frame(s) did not decode and were skipped")
        if self.report.out_of_order:
            self.report.note(
                f"{self.report.out_of_order} message(s) arrived more than {REORDER_MESSAGES} "
                "messages out of log-time order and were dropped"
            )

    # -- message streams ---------------------------------------------------------------------

    def _topics(self) -> list[str]:
        extra = [GEOREF_TOPIC] * self.has_georef + [TRUTH_TOPIC] * self.has_truth
        return [self.topic, *extra]

    def _indexed(self, f: BinaryIO, summary: Summary) -> Iterator[_Message]:
        """Through the index; a chunk failing its CRC is skipped by restarting after its end."""
        reader = SeekingReader(f, validate_crcs=True)
        origin = self.origin_ns
        start_ns = last_ns = origin + round(self._start * 1e9)
        if self._start > 0 and self.has_georef:  # the georeference in force at the seek point
            try:
                for schema, channel, msg in reader.iter_messages(
                    topics=[GEOREF_TOPIC], ending_before=start_ns, reverse=True
                ):
                    yield (msg.log_time, schema, channel, msg.data)
                    break
            except PARSE_ERRORS as exc:
                self.report.note(f"the georeference before the seek point is lost: {exc}")
        if self._start > 0 and self.is_video:  # video decodes from the keyframe before it
            start_ns = self._keyframe_before(reader, start_ns)
        while True:
            try:
                for schema, channel, msg in reader.iter_messages(
                    topics=self._topics(), starting_at=start_ns, log_time_order=True
                ):
                    last_ns = msg.log_time
                    yield (msg.log_time, schema, channel, msg.data)
                return
            except PARSE_ERRORS as exc:
                chunk = _corrupt_chunk(summary, exc)
                if chunk is None:
                    self.report.damage = (
                        f"a chunk after t={(last_ns - origin) / 1e9:.3f} s {damage_reason(exc)}; "
                        "the replay stops there"
                    )
                    return
                self.report.corrupt_chunks.append(chunk)
                start_ns = chunk.end_ns + 1

    def _keyframe_before(self, reader: SeekingReader, start_ns: int) -> int:
        """Log time of the last keyframe at or before `start_ns` (itself when there is none)."""
        try:
            for schema, channel, msg in reader.iter_messages(
                topics=[self.topic], ending_before=start_ns + 1, reverse=True
            ):
                fmt, unit = video_message(schema, channel, msg.data)
                if fmt in VIDEO_FORMATS and is_keyframe(unit, fmt):
                    return msg.log_time
        except PARSE_ERRORS as exc:
            self.report.note(f"the keyframe before the seek point is lost: {exc}")
        return start_ns

    def _streamed(self, f: BinaryIO) -> Iterator[_Message]:
        """Front to back through a reorder window: a heap of at most REORDER_MESSAGES."""
        wanted = set(self._topics())
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        heap: list[tuple[int, int, _Message]] = []
        held = 0  # payload bytes in the heap
        emitted = -1  # log time of the last message let out
        start_ns = self.origin_ns + round(self._start * 1e9)
        last_read = self.origin_ns

        def release() -> Iterator[_Message]:
            nonlocal held, emitted
            _, _, item = heapq.heappop(heap)
            held -= len(item[3])
            if item[0] < emitted:
                self.report.out_of_order += 1
                return
            emitted = item[0]
            yield item

        try:
            for seq, record in enumerate(stream_records(f, self.path)):
                if isinstance(record, CorruptChunk):
                    self.report.corrupt_chunks.append(record)
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    last_read = record.log_time
                    channel = channels.get(record.channel_id)
                    if channel is None or channel.topic not in wanted:
                        continue
                    early = record.log_time < start_ns
                    if early and channel.topic != GEOREF_TOPIC and not self.is_video:
                        continue  # (video from the start: its frames decode from a keyframe)
                    item = (record.log_time, schemas.get(channel.schema_id), channel, record.data)
                    heapq.heappush(heap, (record.log_time, seq, item))
                    held += len(record.data)
                    while len(heap) > REORDER_MESSAGES or (len(heap) > 1 and held > REORDER_BYTES):
                        yield from release()
        except DamagedRecordingError as exc:
            where = f"{exc.reason} at byte {exc.offset:,} of {exc.size:,}"
            where += f", after t={(last_read - self.origin_ns) / 1e9:.3f} s"
            self.report.damage = where
        while heap:
            yield from release()

    # -- frames -------------------------------------------------------------------------------

    def _frames(self, messages: Iterator[_Message]) -> Iterator[Frame]:
        georef: Georeference | None = None
        truth: tuple[int, tuple[TruthTarget, ...]] | None = None
        decoders: dict[int, ImageDecoder] = {}
        videos: dict[int, VideoChannelDecoder] = {}
        # what was in force when each video message was logged, until its picture comes out
        held: dict[int, tuple[Georeference | None, tuple[TruthTarget, ...] | None]] = {}
        start_ns = self.origin_ns + round(self._start * 1e9)

        def frame(
            log_time: int,
            image: np.ndarray,
            geo: Georeference | None,
            seen: tuple[TruthTarget, ...] | None,
        ) -> Frame | None:
            if log_time < start_ns:
                return None  # decoded from the keyframe before the seek point
            f = Frame(
                index=self.report.frames,
                timestamp=(log_time - self.origin_ns) / 1e9,
                image=image,
                georef=geo or self._fallback_georef(image),
                truth=seen,
            )
            self.report.frames += 1
            return f

        try:
            for log_time, schema, channel, data in messages:
                if channel.topic == GEOREF_TOPIC:
                    georef = self._parse_georef(data) or georef
                    continue
                if channel.topic == TRUTH_TOPIC:
                    parsed = self._parse_truth(data)
                    truth = None if parsed is None else (log_time, parsed)
                    continue
                seen = truth[1] if truth is not None and truth[0] == log_time else None
                if schema is not None and schema.name == VIDEO_SCHEMA:
                    video = videos.get(channel.id)
                    if video is None:
                        video = videos[channel.id] = VideoChannelDecoder(schema, channel)
                    held[log_time] = (georef, seen)
                    for t, image in video.feed(log_time, data):
                        f = frame(t, image, *held.pop(t, (georef, None)))
                        if f is not None:
                            yield f
                    continue
                decoder = decoders.get(channel.id)
                if decoder is None:
                    decoder = decoders[channel.id] = ImageDecoder(schema, channel)
                try:
                    image = decoder.decode(data)
                except ImageDecodeError:
                    self.report.undecodable += 1
                    continue
                f = frame(log_time, image, georef, seen)
                if f is not None:
                    yield f
            for video in videos.values():  # the pictures the decoders still hold
                for t, image in video.flush():
                    f = frame(t, image, *held.pop(t, (georef, None)))
                    if f is not None:
                        yield f
        finally:
            for video in videos.values():
                self.report.undecodable += video.undecodable
                self.report.frames_before_keyframe += video.skipped_before_keyframe
                for note in video.notes(self._describe_time):
                    self.report.note(note)

    def _describe_time(self, log_time: int | None) -> str:
        return "never" if log_time is None else f"t={(log_time - self.origin_ns) / 1e9:.3f} s"

    def _parse_georef(self, data: bytes) -> Georeference | None:
        try:
            return georef_from_json(json.loads(data))
        except (ValueError, KeyError, TypeError) as exc:
            self.report.note(f"a georeference message is malformed and was ignored ({exc})")
            return None

    def _parse_truth(self, data: bytes) -> tuple[TruthTarget, ...] | None:
        try:
            return truth_from_json(json.loads(data))
        except (ValueError, KeyError, TypeError) as exc:
            self.report.note(f"a ground-truth message is malformed and was ignored ({exc})")
            return None

    def _fallback_georef(self, image: np.ndarray) -> Georeference:
        """The caller's scale (or 1 m/px), with the image centre over the home point."""
        h, w = image.shape[:2]
        if self._mpp is None:
            self.report.note(
                "the recording has no georeference and no metres per pixel was given: "
                "assuming 1 m per pixel"
            )
        return Georeference.overhead(self._mpp or 1.0, (w / 2.0, h / 2.0), self._home)


def _corrupt_chunk(summary: Summary, exc: Exception) -> CorruptChunk | None:
    """The indexed chunk a CRC failure came from, matched by its header fields."""
    chunk = getattr(exc, "record", None)
    if not isinstance(exc, CRCValidationError) or not isinstance(chunk, Chunk):
        return None
    for ci in summary.chunk_indexes:
        if (ci.message_start_time, ci.message_end_time, ci.uncompressed_size) == (
            chunk.message_start_time,
            chunk.message_end_time,
            chunk.uncompressed_size,
        ):
            return CorruptChunk(
                ci.chunk_start_offset,
                ci.message_start_time,
                ci.message_end_time,
                damage_reason(exc),
            )
    return None


def choose_image_topic(info: RecordingInfo, topic: str | None) -> str:
    """The asked topic when it is video, else the only video topic; a SourceError otherwise."""
    by_topic = {c.topic: c for c in info.channels}
    listing = ", ".join(
        f"{c.topic} ({c.schema_name or 'no schema'}, {c.message_encoding})" for c in info.channels
    )
    if topic is not None:
        channel = by_topic.get(topic)
        if channel is None:
            raise SourceError(
                f"{info.path} has no topic {topic}; "
                + (f"its topics: {listing}" if listing else "it has no channels")
            )
        if channel.schema_name not in FRAME_SCHEMAS:
            raise SourceError(
                f"topic {topic} carries {channel.schema_name or 'no schema'}, which is not an "
                f"image (supported: {', '.join(FRAME_SCHEMAS)})"
            )
        if channel.message_encoding not in _DECODABLE:
            raise SourceError(
                f"topic {topic}: message encoding {channel.message_encoding!r} is unknown "
                f"(supported: {', '.join(_DECODABLE)})"
            )
        return topic
    video = info.video_topics
    if len(video) == 1:
        return video[0]
    if len(video) > 1:
        raise SourceError(
            f"{info.path} has several image topics ({', '.join(video)}): choose one with --topic"
        )
    damage = f" (and it is damaged: {info.damage})" if info.damage else ""
    if not info.channels:
        raise SourceError(f"{info.path} has no channels, so no image topic{damage}")
    raise SourceError(f"{info.path} has no image topic; its channels: {listing}{damage}")
