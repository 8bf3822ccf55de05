"""MOT reader and `uavgcs bench prediction` on a small file with known motion."""

import json
from pathlib import Path

import numpy as np
import pytest
from shared_data import shared_path

from gcs.cli import main
from pipeline.errors import SourceError
from replay.mot import read_mot


def _write_mot(path: Path) -> None:
    rng = np.random.default_rng(0)
    lines = []
    for tid, (vx, vy) in enumerate([(2.0, 0.5), (-1.0, 1.5), (0.5, -2.0)], 1):
        for f in range(80):
            if tid == 2 and 30 <= f < 34:
                continue  # a gap: the filter must coast
            x = 500 + vx * f + 0.1 * f * np.sin(f / 9) + rng.normal(0, 0.5)
            y = 400 + vy * f + rng.normal(0, 0.5)
            lines.append(f"{f},{tid},{round(x)},{round(y)},20,30,1,1,1")
    path.write_text("\n".join(lines) + "\n")


def test_read_mot(tmp_path: Path) -> None:
    p = tmp_path / "gt.txt"
    _write_mot(p)
    tracks = read_mot(p)
    assert sorted(tracks) == [1, 2, 3]
    assert len(tracks[2].frames) == 76
    assert tracks[1].centers[0] == pytest.approx(tracks[1].boxes[0, :2] + [10, 15])


@pytest.mark.parametrize("text", ["", "1,2,3\n", "0,1,a,2,3,4\n", "0,1,1,1,1,1\n0,1,2,2,2,2\n"])
def test_read_mot_rejects_bad_files(tmp_path: Path, text: str) -> None:
    p = tmp_path / "bad.txt"
    p.write_text(text)
    with pytest.raises(SourceError):
        read_mot(p)


def test_bench_prediction_json_shape_and_kalman_wins(tmp_path: Path) -> None:
    p = tmp_path / "gt.txt"
    _write_mot(p)
    out = tmp_path / "pred.json"
    assert main(["bench", "prediction", "--mot", str(p), "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    figures.pop("_meta")
    assert sorted(figures, key=int) == ["5", "10", "20", "30"]
    for by_method in figures.values():
        assert set(by_method) == {"kalman", "last_seen", "two_point"}
        for stats in by_method.values():
            assert set(stats) == {"mean", "p90"}
            assert stats["p90"] >= 0
        # steady motion with jitter: the filter beats both baselines
        assert by_method["kalman"]["mean"] < by_method["two_point"]["mean"]
        assert by_method["kalman"]["mean"] < by_method["last_seen"]["mean"]


def test_bench_prediction_missing_file_is_one_clear_error(tmp_path: Path, capsys) -> None:
    assert main(["bench", "prediction", "--mot", str(tmp_path / "nope.txt")]) == 2
    assert "cannot read MOT file" in capsys.readouterr().err


def test_real_mdmt_file_reads() -> None:
    tracks = read_mot(shared_path("tracking", "mdmt_gt", "34-1.txt"))
    assert len(tracks) == 48


def test_without_the_reference_data_the_benchmark_says_what_it_skipped(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)  # a user's clone: no ../shared beside it
    assert main(["bench", "prediction"]) == 0
    out = capsys.readouterr().out
    assert "note: bench prediction skipped: no ../shared/data/tracking/mdmt_gt (pass --mot" in out
