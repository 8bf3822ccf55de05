"""Frame feeds the console can pause, step and seek: a synthetic scene or an MCAP recording.

The engine only iterates frames; a replay also needs "where am I" and "jump to t". A synthetic
scene renders any frame on demand, so seeking is indexing; an MCAP recording seeks by restarting
its stream at a time (the source reads the file's index, so that is cheap).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from pipeline.errors import ConfigError
from pipeline.types import Frame

if TYPE_CHECKING:
    from replay.synthetic import SyntheticScene


class FrameFeed(Protocol):
    """A replayable frame source: `next_frame()` until None, `seek(t)` to jump."""

    label: str
    duration_s: float | None

    def next_frame(self) -> Frame | None: ...

    def seek(self, seconds: float) -> None: ...


class SceneFeed:
    """Frames of a synthetic scene, rendered on demand (the scene is read-only: shareable)."""

    def __init__(self, scene: SyntheticScene) -> None:
        self.scene = scene
        self.label = f"synthetic:{scene.spec.name}:{scene.seed}"
        self.fps = scene.spec.fps
        self.duration_s: float | None = len(scene) / scene.spec.fps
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


class McapFeed:
    """Frames of an MCAP recording; a seek restarts the stream at that time."""

    def __init__(self, path: str | Path, topic: str | None = None) -> None:
        from replay.mcap_source import McapFrameSource

        self.source = McapFrameSource(path, topic=topic)
        self.label = f"{Path(path).name} [{self.source.topic}]"
        self.duration_s = self.source.duration_s or None
        self._frames: Iterator[Frame] = iter(self.source)

    def next_frame(self) -> Frame | None:
        return next(self._frames, None)

    def seek(self, seconds: float) -> None:
        end = self.duration_s or math.inf
        self.source.seek(min(max(0.0, seconds), end))
        self._frames = iter(self.source)


def open_feed(spec: str, topic: str | None = None, duration_s: float | None = None) -> FrameFeed:
    """`synthetic:SCENARIO[:SEED]` or a path to an .mcap file, as the --source option says."""
    if topic is not None and not spec.endswith(".mcap"):
        raise ConfigError("--topic applies to an .mcap source only")
    if spec.startswith("synthetic:"):
        parts = spec.split(":")
        if len(parts) not in (2, 3) or not parts[1]:
            raise ConfigError(f"--source {spec!r}: expected synthetic:SCENARIO[:SEED]")
        try:
            seed = int(parts[2]) if len(parts) == 3 else 0
        except ValueError:
            raise ConfigError(f"--source {spec!r}: the seed must be an integer") from None
        return SceneFeed.open(parts[1], seed, duration_s)
    if spec.endswith(".mcap"):
        return McapFeed(spec, topic)
    raise ConfigError(f"--source {spec!r}: expected synthetic:SCENARIO[:SEED] or FILE.mcap")
