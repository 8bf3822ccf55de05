"""TSPLIB reader and `uavgcs bench planning` end to end on tiny inputs."""

import json
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main
from pipeline.errors import SourceError
from replay.tsplib import read_optima, read_tsp

SQUARE = "\n".join(
    [
        "NAME : square6",
        "TYPE : TSP",
        "DIMENSION : 6",
        "EDGE_WEIGHT_TYPE : EUC_2D",
        "NODE_COORD_SECTION",
        "1 0 0",
        "2 1.0e1 0",
        "3 20 0",
        "4 20 10.6",
        "5 10 10.4",
        "6 0 10",
        "EOF",
    ]
)


def test_read_tsp_uses_tsplib_rounding(tmp_path: Path) -> None:
    p = tmp_path / "square6.tsp"
    p.write_text(SQUARE)
    inst = read_tsp(p)
    assert inst.name == "square6"
    assert inst.n == 6
    d = inst.distance_matrix()
    assert d[0, 1] == 10  # scientific notation read
    assert d[2, 3] == 11  # nint(10.6)
    assert d[3, 4] == 10  # nint(10.002)
    assert d[0, 2] == 20


@pytest.mark.parametrize(
    "text",
    ["NAME: x\nEDGE_WEIGHT_TYPE : GEO\nDIMENSION : 1\nNODE_COORD_SECTION\n1 0 0\n",
     "NAME: x\nEDGE_WEIGHT_TYPE : EUC_2D\nDIMENSION : 3\nNODE_COORD_SECTION\n1 0 0\n",
     "NAME: x\nEDGE_WEIGHT_TYPE : EUC_2D\nDIMENSION : 1\nNODE_COORD_SECTION\n1 a b\n"],
)  # fmt: skip
def test_read_tsp_rejects_unsupported_or_broken_files(tmp_path: Path, text: str) -> None:
    p = tmp_path / "x.tsp"
    p.write_text(text)
    with pytest.raises(SourceError):
        read_tsp(p)


def test_bench_planning_end_to_end(tmp_path: Path) -> None:
    (tmp_path / "square6.tsp").write_text(SQUARE)
    (tmp_path / "optima.csv").write_text("name,n,optimum\nsquare6,6,61\n")
    assert read_optima(tmp_path / "optima.csv") == {"square6": 61.0}
    out = tmp_path / "plan.json"
    args = ["bench", "planning", "--tsplib", str(tmp_path), "--time-limit", "0.05",
            "--variants", "aco,ant-system,aco-no-crossover", "--sizes", "5,13",
            "--scenes", "1", "--json", str(out)]  # fmt: skip
    assert main(args) == 0
    fig = json.loads(out.read_text())
    for solver in ("aco", "ant-system", "aco-no-crossover"):
        assert fig["tsplib"][solver]["square6"]["gap_pct"] == pytest.approx(0.0)
    small = fig["moving"]["5"]
    assert small["planner_equal_hk"] == 1.0
    assert small["planner_s"] == pytest.approx(small["held_karp_s"])
    assert small["greedy_intercept_s"] >= small["held_karp_s"] - 1e-9
    assert "held_karp_s" not in fig["moving"]["13"]
    assert np.isfinite(fig["replan"]["warm_ms"])


def test_bench_planning_bad_options(tmp_path: Path, capsys) -> None:
    assert main(["bench", "planning", "--skip-tsplib", "--sizes", "x"]) == 2
    assert main(["bench", "planning", "--tsplib", str(tmp_path), "--variants", "nope"]) == 2
    assert "unknown solver" in capsys.readouterr().err
