"""`uavgcs replay-batch`: a report per recording and one summary table; a bad file is reported
and the others are replayed."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from gcs.cli import main

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "sample.mcap"


def test_a_report_per_recording_and_one_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    twin = tmp_path / "copy" / "sample.mcap"  # same name, another folder
    twin.parent.mkdir()
    shutil.copy(SAMPLE, twin)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file")
    out = tmp_path / "out"
    args = ["replay-batch", str(SAMPLE), str(bad), str(twin), "--out", str(out)]
    code = main([*args, "--observer", "truth", "--max-frames", "30", "--no-progress"])
    assert code == 1  # one recording failed; the others are replayed
    for folder in ("sample", "sample-2"):
        assert (out / folder / "report.md").is_file()
        assert json.loads((out / folder / "summary.json").read_text())["frames"] == 30
    summary = json.loads((out / "summary.json").read_text())
    assert [r["recording"] for r in summary["recordings"]] == [str(SAMPLE), str(twin)]
    assert summary["recordings"][0]["mission_time_s"] == summary["recordings"][1]["mission_time_s"]
    assert summary["failures"] == [
        {"unit": str(bad), "error": f"{bad} is not an MCAP file (it starts with b'not an m')"}
    ]
    table = (out / "summary.md").read_text().splitlines()
    rows = [line for line in table if line.startswith("| ")][1:]  # under the header
    assert [line.split(" | ")[0] for line in rows] == ["| sample", "| bad", "| sample-2"]
    assert "failed:" in rows[1]
    for column in ("recording", "visited", "mission s", "precision@20 / AUC", "ended by"):
        assert any(line.startswith(f"- **{column}**: ") for line in table)  # every one explained
    assert "Traceback" not in capsys.readouterr().err
