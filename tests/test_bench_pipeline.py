"""`uavgcs bench pipeline` runs the four loops and writes their figures."""

from __future__ import annotations

import json
from pathlib import Path

from gcs.cli import main


def test_bench_pipeline_writes_figures(tmp_path: Path, capsys):
    out = tmp_path / "pipeline.json"
    assert main(["bench", "pipeline", "--frames", "40", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    assert figures["live_view_us_per_frame"] >= 0
    for key in ("full", "full_live_view", "truth", "render"):
        assert figures[key]["frames"] == 40
        assert figures[key]["frames_per_s"] > 0
    assert figures["render"]["frames_per_s"] > figures["full"]["frames_per_s"]
    assert "engine + KCF tracker" in capsys.readouterr().out
