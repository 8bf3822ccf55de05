"""The small recording shipped in data/: what the demo and the replay tests start from."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from replay.mcap_source import McapFrameSource

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "sample.mcap"


def test_sample_is_a_synthetic_paper_multi_recording_with_truth() -> None:
    source = McapFrameSource(SAMPLE)
    assert source.info.size < 8 * 2**20  # "a few MB"
    meta = source.info.metadata["uavgcs"]
    assert json.loads(meta["scenario"])["name"] == "paper-multi"
    assert meta["seed"] == "0"
    frames = list(source)
    assert len(frames) == 100
    assert frames[-1].timestamp == pytest.approx(9.9)
    assert {f.image.shape for f in frames} == {(480, 640, 3)}
    assert all(len(f.truth) == 6 for f in frames)
    assert source.georef_source == "recording"
    assert frames[0].georef.metres_per_pixel == pytest.approx(0.25)
    assert source.report.notes == []
