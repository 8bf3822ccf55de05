"""Frame feeds the console can pause, step and seek: a synthetic scene, a recording, a video.

The engine only iterates frames; a replay also needs "where am I" and "jump to t". A synthetic
scene renders any frame on demand, so seeking is indexing; an MCAP recording or a video file
seeks by restarting its stream at a time (the MCAP index, the container's keyframes make that
cheap). A live stream cannot seek: its seek is refused with a message.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING, Protocol

from pipeline.camera import Georeferencer, GeorefOptions
from pipeline.errors import ConfigError
from pipeline.types import Frame

if TYPE_CHECKING:
    from replay.open_source import FrameSource
    from replay.synthetic import SyntheticScene


class FrameFeed(Protocol):
    """A replayable frame source: `next_frame()` until None, `seek(t)` to jump."""

    label: str
    duration_s: float | None
    georeference: Georeferencer | None  # a live one maps each frame from the telemetry

    def next_frame(self) -> Frame | None: ...

    def seek(self, seconds: float) -> None: ...


class SceneFeed:
    """Frames of a synthetic scene, rendered on demand (the scene is read-only: shareable)."""

    def __init__(self, scene: SyntheticScene) -> None:
        self.scene = scene
        self.label = f"synthetic:{scene.spec.name}:{scene.seed}"
        self.fps = scene.spec.fps
        self.duration_s: float | None = len(scene) / scene.spec.fps
        self.georeference: Georeferencer | None = None
        self._next = 0

    @classmethod
    def open(cls, scenario: str, seed: int = 0, duration_s: float | None = None) -> SceneFeed:
        from replay.scenario import load_scenario
        from replay.synthetic import SyntheticScene

        spec = load_scenario(scenario)
        if duration_s is not None:
            spec = spec.replace(duration_s=duration_s)
        return cls(SyntheticScene(spec, seed=seed))

    def next_frame(self) -> Frame | None:
        if self._next >= len(self.scene):
            return None
        frame = self.scene.frame(self._next)
        self._next += 1
        return frame

    def seek(self, seconds: float) -> None:
        self._next = min(len(self.scene) - 1, max(0, round(seconds * self.fps)))


class SourceFeed:
    """Frames of a recording, a video file or a stream; a seek restarts the stream there."""

    def __init__(self, source: FrameSource) -> None:
        from replay.open_source import georeference_of

        self.source = source
        self.label = f"{source.path.name} [{source.topic}]"
        self.duration_s = source.duration_s or None
        self.georeference = georeference_of(source)
        self._frames: Iterator[Frame] = iter(source)

    def next_frame(self) -> Frame | None:
        return next(self._frames, None)

    def seek(self, seconds: float) -> None:
        if self.source.frame_count == 0 and not self.duration_s:
            return  # a live stream: there is only now
        end = self.duration_s or math.inf
        self.source.seek(min(max(0.0, seconds), end))
        self._frames = iter(self.source)


def open_feed(
    spec: str,
    topic: str | None = None,
    duration_s: float | None = None,
    georef: GeorefOptions | None = None,
) -> FrameFeed:
    """`synthetic:SCENARIO[:SEED]`, an .mcap file, a video file or a stream URL (--source)."""
    from replay.open_source import open_source
    from replay.source_spec import SPEC_HELP, is_file_source

    if spec.startswith("synthetic:"):
        if topic is not None:
            raise ConfigError("--topic applies to an .mcap source only")
        parts = spec.split(":")
        if len(parts) not in (2, 3) or not parts[1]:
            raise ConfigError(f"--source {spec!r}: expected synthetic:SCENARIO[:SEED]")
        try:
            seed = int(parts[2]) if len(parts) == 3 else 0
        except ValueError:
            raise ConfigError(f"--source {spec!r}: the seed must be an integer") from None
        return SceneFeed.open(parts[1], seed, duration_s)
    if is_file_source(spec):
        return SourceFeed(open_source(spec, topic=topic, georef=georef))
    raise ConfigError(f"--source {spec!r}: expected synthetic:SCENARIO[:SEED], {SPEC_HELP}")
