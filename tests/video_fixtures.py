"""Video written in the test: synthetic frames encoded by PyAV; live senders are the library's
(`replay.video_send.Sender`, a real encoder over loopback UDP)."""

from __future__ import annotations

from pathlib import Path

from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene
from replay.video_encode import write_video_file


def scene(seconds: float = 2.0, scenario: str = "paper-multi", seed: int = 0) -> SyntheticScene:
    return SyntheticScene(load_scenario(scenario).replace(duration_s=seconds), seed=seed)


def scene_video(path: Path, seconds: float = 2.0, **kwargs) -> SyntheticScene:
    """An MP4 (or any suffix) of a synthetic scene; returns the scene it shows."""
    s = scene(seconds)
    write_video_file(path, s, s.spec.fps, **kwargs)
    return s
