"""Frames from a video file (MP4, MKV, MPEG-TS, ...), decoded by FFmpeg's libraries through PyAV.

Any container and codec the FFmpeg build in PyAV's wheel reads works; nothing is shelled out.
Frame times come from the container (presentation timestamps, counted from the stream's start),
so a variable-rate file replays on its own clock. A seek jumps to the keyframe before the time and
decodes forward to it, so the next frame is the first at or after the time asked for.

Damage is reported, not raised: a file that ends mid-stream (truncated) delivers every frame
before the break and `report.damage` says where it broke; a packet that does not decode is
skipped and counted. A file whose index is lost (an MP4 cut before its `moov` box) cannot be
read at all and says so.

A video has no georeference of its own: the caller's `Georeferencer` (a fixed scale, or the
vehicle's telemetry and the camera's field of view) gives each frame its pixel -> ground map.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import numpy as np

from pipeline.camera import Georeferencer
from pipeline.errors import SourceError
from pipeline.types import Frame
from replay.seek_point import SeekPoint
from replay.source_report import SourceReport


def to_bgr(frame: av.VideoFrame) -> np.ndarray:
    """A decoded picture as BGR uint8 HxWx3 (FFmpeg's swscale does the colour conversion)."""
    return frame.to_ndarray(format="bgr24")


def av_reason(exc: Exception) -> str:
    """FFmpeg's own words for an error, without PyAV's errno prefix."""
    text = getattr(exc, "strerror", None) or str(exc)
    return str(text).rstrip(".")


def existing_video(path: str | Path) -> Path:
    """`path`, or a SourceError when there is no such file (said before anything else about it:
    a mistyped name is the likeliest mistake)."""
    path = Path(path)
    if not path.is_file():
        raise SourceError(f"{path}: no such video file")
    return path


class VideoFrameSource(SeekPoint):
    """Iterate it for `Frame`s; `seek(seconds)` sets where the next pass starts.

    Frames come as fast as they decode (the mission loop paces them). Timestamps are seconds
    since the video stream's first frame, whatever the seek point.
    """

    has_truth = False
    has_georef = False
    what = "video"

    def __init__(
        self, path: str | Path, *, georeference: Georeferencer, start: float = 0.0
    ) -> None:
        self.path = existing_video(path)
        self.georeference = georeference
        with self._open() as container:
            stream = self._stream(container)
            self.codec = stream.codec_context.name
            self.width, self.height = stream.codec_context.width, stream.codec_context.height
            self._time_base = stream.time_base or Fraction(1, 90000)
            self._origin = stream.start_time or 0
            rate = stream.average_rate or stream.guessed_rate
            self.fps = float(rate) if rate else 0.0
            if stream.duration:
                self.duration_s = float(stream.duration * self._time_base)
            else:
                self.duration_s = (container.duration or 0) / 1e6
            frames = stream.frames or round(self.duration_s * self.fps)
            self.frame_count = int(frames)
        self.topic = f"video stream 0 ({self.codec} {self.width}x{self.height})"
        self.origin_ns = 0
        self.report = SourceReport()
        self.seek(start)

    # -- the attributes a replay reports --------------------------------------------------------

    @property
    def georef_source(self) -> str:
        return self.georeference.description

    @property
    def metadata(self) -> dict[str, str]:
        return {"video": str(self.path), "codec": self.codec}

    # -- decoding -------------------------------------------------------------------------------

    def _open(self) -> Any:
        try:
            return av.open(str(self.path), mode="r")
        except av.FFmpegError as exc:
            raise SourceError(f"{self.path} is not a readable video: {av_reason(exc)}") from None

    def _stream(self, container: Any) -> Any:
        if not container.streams.video:
            raise SourceError(f"{self.path} has no video stream")
        stream = container.streams.video[0]
        if stream.codec_context is None or not stream.codec_context.width:
            raise SourceError(f"{self.path}: its video codec is unknown to this FFmpeg build")
        stream.thread_type = "AUTO"  # frame threads: FFmpeg decodes on every core
        return stream

    def __iter__(self) -> Iterator[Frame]:
        self.report = SourceReport()
        if self.fps == 0.0:
            self.report.note("the video states no frame rate; frame times are the container's")
        container = self._open()
        try:
            stream = self._stream(container)
            if self._start > 0:
                target = self._origin + round(self._start / self._time_base)
                container.seek(target, stream=stream, backward=True)
            yield from self._frames(container, stream)
        finally:
            container.close()
            if self.report.undecodable:
                self.report.note(f"{self.report.undecodable} packet(s) did not decode: skipped")

    def _frames(self, container: Any, stream: Any) -> Iterator[Frame]:
        half_frame = 0.5 / self.fps if self.fps else 0.0
        last_t = -math.inf
        packets = container.demux(stream)
        while True:
            try:
                packet = next(packets)
            except StopIteration:
                break
            except av.FFmpegError as exc:
                self._damaged(f"the file is unreadable ({av_reason(exc)})", last_t)
                return
            try:
                decoded = packet.decode()
            except av.FFmpegError:
                self.report.undecodable += 1
                continue
            for picture in decoded:
                t = self._time(picture, last_t)
                if t + half_frame < self._start:
                    continue  # decoding forward from the keyframe before the seek point
                last_t = t
                yield self._frame(picture, t)
        self._check_length(last_t)

    def _time(self, picture: av.VideoFrame, last_t: float) -> float:
        if picture.pts is None:  # no timestamp: one frame interval after the last
            step = 1.0 / self.fps if self.fps else 0.0
            return 0.0 if last_t == -math.inf else last_t + step
        return float((picture.pts - self._origin) * self._time_base)

    def _frame(self, picture: av.VideoFrame, t: float) -> Frame:
        image = to_bgr(picture)
        h, w = image.shape[:2]
        frame = Frame(
            index=self.report.frames,
            timestamp=t,
            image=image,
            georef=self.georeference.georef(w, h, None),
        )
        self.report.frames += 1
        return frame

    def _check_length(self, last_t: float) -> None:
        """A video that ends well short of the length its header states was truncated."""
        expected = self.duration_s - (1.0 / self.fps if self.fps else 0.0)
        if self.duration_s and last_t < expected - 0.5:
            self._damaged(
                f"the video ends at t={max(last_t, 0.0):.3f} s, short of the "
                f"{self.duration_s:.3f} s its header states (truncated)",
                last_t,
            )

    def _damaged(self, reason: str, last_t: float) -> None:
        if self.report.damage is None:
            where = "" if last_t == -math.inf else f" after t={last_t:.3f} s"
            self.report.damage = reason if "t=" in reason else reason + where
