"""One `--source` (or replay FILE) -> the frame source that reads it.

An `.mcap` recording, a video file (by its suffix), or a live stream URL (rtsp://, udp://,
rtp://). Recordings carry their own georeference; video files and streams take the operator's
(`GeorefOptions`: a fixed scale, or the camera's field of view with the vehicle's telemetry) and
refuse to open without one. Synthetic scenes are the console's own feed (`gcs.console.feed`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Protocol

from pipeline.camera import Georeferencer, GeorefOptions
from pipeline.errors import ConfigError
from pipeline.types import Frame
from replay.mcap_source import McapFrameSource
from replay.source_report import SourceReport
from replay.source_spec import SPEC_HELP, is_stream_url, is_video_file
from replay.video_source import VideoFrameSource, existing_video
from replay.video_stream import LiveVideoSource


class FrameSource(Protocol):
    """What the replay and the console need of a source besides its frames."""

    path: Path
    topic: str
    report: SourceReport
    has_truth: bool
    frame_count: int
    duration_s: float
    origin_ns: int

    @property
    def start(self) -> float: ...

    @property
    def georef_source(self) -> str: ...

    @property
    def metadata(self) -> dict[str, str]: ...

    def seek(self, seconds: float) -> None: ...

    def __iter__(self) -> Iterator[Frame]: ...


def georeference_of(source: object) -> Georeferencer | None:
    """The source's georeferencer when the operator's options give its frames their map."""
    return getattr(source, "georeference", None)


def open_source(
    spec: str,
    *,
    topic: str | None = None,
    georef: GeorefOptions | None = None,
    start: float = 0.0,
    notice: Callable[[str], None] | None = None,
) -> McapFrameSource | VideoFrameSource | LiveVideoSource:
    """The source for `spec`; `notice` hears a live stream's stalls and recoveries at once."""
    georef = georef or GeorefOptions()
    if topic is not None and not spec.endswith(".mcap"):
        raise ConfigError("--topic applies to an .mcap source only")
    if is_stream_url(spec):
        if start:
            raise ConfigError("a live stream cannot start at a time (--start)")
        return LiveVideoSource(spec, georeference=georef.choose(spec), notice=notice)
    if spec.endswith(".mcap"):
        return McapFrameSource(
            spec, topic=topic, metres_per_pixel=georef.metres_per_pixel, home=georef.home,
            start=start,
        )  # fmt: skip
    if is_video_file(spec):
        path = existing_video(spec)  # before its georeference: a mistyped name says so
        return VideoFrameSource(path, georeference=georef.choose(spec), start=start)
    raise ConfigError(f"{spec!r} is not a source: expected {SPEC_HELP}")
