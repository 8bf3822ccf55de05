"""Encoding frames as H.264/H.265 with PyAV: Annex B access units for MCAP, and video files.

`AccessUnitEncoder` makes what `foxglove.CompressedVideo` carries: one access unit per frame in
Annex B byte-stream form, every keyframe with its parameter sets in band (x264/x265 write them
there when no global header is asked for), no B-frames (zero-latency tuning), so each frame's
packet comes out as the frame goes in and a player can start at any keyframe.
`write_video_file` writes frames as an MP4/MKV/TS file (tests, benchmarks, demos).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from pipeline.errors import ConfigError, GcsError
from pipeline.types import Frame

# --video choice -> (FFmpeg encoder, the CompressedVideo format string)
VIDEO_CODECS: dict[str, tuple[str, str]] = {
    "h264": ("libx264", "h264"),
    "h265": ("libx265", "h265"),
}
_TIME_BASE = Fraction(1, 1_000_000)  # microseconds: frame times keep their precision


def check_codec(codec: str) -> None:
    if codec not in VIDEO_CODECS:
        raise ConfigError(f"video codec must be one of {', '.join(VIDEO_CODECS)}, got {codec!r}")


def encoder_options(codec: str, keyframe_interval: int, crf: int) -> dict[str, str]:
    """Fast, zero-latency settings: one packet per frame, a keyframe every `keyframe_interval`."""
    if codec == "libx265":
        params = f"log-level=error:keyint={keyframe_interval}:bframes=0:repeat-headers=1"
        return {
            "preset": "ultrafast",
            "tune": "zerolatency",
            "crf": str(crf),
            "x265-params": params,
        }
    return {
        "preset": "veryfast",
        "tune": "zerolatency",
        "crf": str(crf),
        "g": str(keyframe_interval),
        "bf": "0",
    }


@dataclass(frozen=True)
class AccessUnit:
    """One encoded frame: Annex B bytes, whether it is a keyframe, and the frame's time."""

    data: bytes
    keyframe: bool
    timestamp: float


class AccessUnitEncoder:
    """Frames in, access units out (in frame order); `flush()` returns what the encoder held."""

    def __init__(self, codec: str = "h264", *, keyframe_interval: int = 30, crf: int = 23) -> None:
        check_codec(codec)
        if keyframe_interval < 1 or not 0 <= crf <= 51:
            raise ConfigError("keyframe interval must be >= 1 and crf 0..51")
        self.codec = codec
        self.format = VIDEO_CODECS[codec][1]
        self._encoder_name = VIDEO_CODECS[codec][0]
        self._options = encoder_options(self._encoder_name, keyframe_interval, crf)
        self._ctx: av.VideoCodecContext | None = None
        self._size: tuple[int, int] | None = None
        self._times: dict[int, float] = {}

    def _open(self, width: int, height: int) -> av.VideoCodecContext:
        if width % 2 or height % 2:
            raise ConfigError(f"{self.codec} video needs an even frame size, got {width}x{height}")
        ctx = av.CodecContext.create(self._encoder_name, "w")
        assert isinstance(ctx, av.VideoCodecContext)  # a video encoder's context
        ctx.width, ctx.height, ctx.pix_fmt = width, height, "yuv420p"
        ctx.time_base = _TIME_BASE
        ctx.options = self._options
        ctx.open()
        self._size = (width, height)
        return ctx

    def encode(self, frame: Frame) -> list[AccessUnit]:
        h, w = frame.image.shape[:2]
        if self._ctx is None:
            self._ctx = self._open(w, h)
        elif self._size is not None and (w, h) != self._size:
            raise ConfigError(
                f"frame {frame.index} is {w}x{h}; the video started at {self._size[0]}x"
                f"{self._size[1]} and one video keeps one size"
            )
        picture = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame.image), format="bgr24")
        pts = round(frame.timestamp / _TIME_BASE)
        if self._times and pts <= max(self._times):
            pts = max(self._times) + 1  # equal or backward times: keep the stream monotonic
        picture.pts = pts
        self._times[pts] = frame.timestamp
        return self._units(self._ctx.encode(picture))

    def flush(self) -> list[AccessUnit]:
        if self._ctx is None:
            return []
        units = self._units(self._ctx.encode(None))
        self._ctx = None
        return units

    def _units(self, packets: Iterable[av.Packet]) -> list[AccessUnit]:
        out = []
        for packet in packets:
            if packet.pts not in self._times:
                raise GcsError(f"the {self.codec} encoder returned a packet for no frame")
            t = self._times.pop(packet.pts)
            out.append(AccessUnit(bytes(packet), bool(packet.is_keyframe), t))
        return out


def write_video_file(
    path: str | Path,
    frames: Iterable[Frame],
    fps: float,
    *,
    codec: str = "h264",
    keyframe_interval: int = 30,
    faststart: bool = False,
) -> int:
    """Write frames as a video file at a constant `fps` (container by suffix); the frame count.

    `faststart` puts an MP4's index before the frames, so a truncated file still plays."""
    check_codec(codec)
    rate = Fraction(fps).limit_denominator(1001)
    options = {"movflags": "faststart"} if faststart else {}
    count = 0
    with av.open(str(path), "w", options=options) as container:
        stream = container.add_stream(VIDEO_CODECS[codec][0], rate=rate)
        assert isinstance(stream, av.VideoStream)  # a video codec's stream
        stream.pix_fmt = "yuv420p"
        stream.options = {**encoder_options(VIDEO_CODECS[codec][0], keyframe_interval, 23)}
        for frame in frames:
            if count == 0:
                stream.height, stream.width = frame.image.shape[:2]
            picture = av.VideoFrame.from_ndarray(frame.image, format="bgr24")
            picture.pts = count
            picture.time_base = 1 / rate
            container.mux(stream.encode(picture))
            count += 1
        container.mux(stream.encode(None))
    return count


def iter_units(encoder: AccessUnitEncoder, frames: Iterable[Frame]) -> Iterator[AccessUnit]:
    """Every access unit of `frames`, the encoder flushed at the end."""
    for frame in frames:
        yield from encoder.encode(frame)
    yield from encoder.flush()
