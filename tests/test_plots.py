"""Figures: ground metres, one colour and one id per target everywhere, every mark explained."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib.colors as mcolors
import numpy as np
import pytest

from gcs.cli import main
from replay.frame_dir import write_frame_dir
from replay.palette import target_colour, target_colour_unit
from replay.plots import (
    Flight,
    mission_figure,
    order_panels_figure,
    plot_mission,
    tracking_error_figure,
)
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene

T = np.linspace(0.0, 10.0, 11)


def _tracks() -> dict[int, np.ndarray]:
    return {
        1: np.column_stack([T, 10.0 + T, np.full_like(T, 50.0)]),
        2: np.column_stack([T, np.full_like(T, -30.0), 40.0 - 2 * T]),
    }


def _flights() -> list[Flight]:
    path = np.column_stack([T, 3.0 * T, 5.0 * T])
    comparison = np.column_stack([T, -2.0 * T, 4.0 * T])
    return [
        Flight("experimental", path, {1: (4.0, 12.0, 20.0), 2: (9.0, 27.0, 45.0)},
               {1: (14.0, 50.0)}, [(0.0, (1, 2)), (5.0, (2, 1))], "mission 9.0 s"),
        Flight("comparison", comparison, {2: (8.0, -16.0, 32.0)}, {}, [(0.0, (2, 1))]),
    ]  # fmt: skip


def _legend_labels(fig) -> list[str]:
    legend = fig.axes[0].get_legend() or fig.legends[0]
    return [t.get_text() for t in legend.get_texts()]


def test_mission_figure_is_in_metres_and_takes_in_every_point():
    fig = mission_figure(_tracks(), _flights(), "test")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "east (m)"
    assert ax.get_ylabel() == "north (m)"
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    drawn = [t[:, 1:] for t in _tracks().values()] + [f.path[:, 1:] for f in _flights()]
    points = np.concatenate([*drawn, [[14.0, 50.0]]])  # and the first planned intercept
    assert x0 < points[:, 0].min()
    assert points[:, 0].max() < x1
    assert y0 < points[:, 1].min()
    assert points[:, 1].max() < y1


def test_each_target_has_its_console_colour_and_every_mark_a_legend_entry():
    fig = mission_figure(_tracks(), _flights(), "test")
    colours = {mcolors.to_rgb(line.get_color()) for line in fig.axes[0].get_lines()}
    for tid in (1, 2):
        assert target_colour_unit(tid) in colours
    labels = _legend_labels(fig)
    assert {"target 1", "target 2"} <= set(labels)
    assert "experimental (mission 9.0 s)" in labels
    for mark in ("target start", "caught: #k", "first planned intercept", "home"):
        assert any(label.startswith(mark) for label in labels), mark


def test_tour_positions_are_written_hash_k_never_as_bare_numbers():
    fig = mission_figure(_tracks(), _flights(), "test")
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert {"#1", "#2"} <= set(texts)  # the experimental drone caught 1 then 2
    assert {"1", "2"} <= set(texts)  # ids beside the track starts


def test_order_panels_show_each_drones_order_at_each_moment():
    fig = order_panels_figure(_tracks(), _flights(), [1.0, 6.0], "test")
    first, second = (ax.get_xlabel() for ax in fig.axes[:2])
    assert "experimental: 1 → 2" in first
    assert "comparison: 2 → 1" in first
    assert "experimental: 2" in second  # target 1 caught at 4 s, the order changed at 5 s
    assert "1 →" not in second.split("experimental: ")[1].splitlines()[0]


def test_tracking_error_axis_fits_the_data_not_the_threshold():
    errors = {1: [(t, 0.5 + 0.1 * t) for t in T], 2: [(t, 2.0) for t in T]}
    fig = tracking_error_figure(errors, threshold_px=20.0)
    ax = fig.axes[0]
    assert ax.get_ylim()[1] < 5.0
    assert not any(line.get_label() == "20 px" for line in ax.get_lines())
    assert "largest 2.0 px" in ax.get_title()
    big = tracking_error_figure({1: [(t, 15.0 + t) for t in T]}, threshold_px=20.0)
    assert any(line.get_label() == "20 px" for line in big.axes[0].get_lines())


def test_plot_mission_writes_a_png(tmp_path: Path):
    out = tmp_path / "fig.png"
    plot_mission(out, _tracks(), _flights(), "test")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_truth_ids_start_at_1_in_the_scene_truth_csv_and_match_the_engines(tmp_path: Path):
    scene = SyntheticScene(load_scenario("paper-multi").replace(duration_s=0.2), seed=0)
    ids = [t.target_id for t in scene.truth(0)]
    assert ids == list(range(1, len(ids) + 1))
    write_frame_dir(scene, tmp_path / "out", {})
    with (tmp_path / "out" / "truth.csv").open() as fh:
        assert {int(row["id"]) for row in csv.DictReader(fh)} == set(ids)
    from pipeline.engine import AddTarget, MissionEngine
    from pipeline.engine_config import EngineConfig
    from pipeline.observe import TruthObserver
    from pipeline.types import Telemetry

    engine = MissionEngine(EngineConfig(), observer=TruthObserver())
    frame = scene.frame(0)
    marks = [AddTarget(t.box) for t in frame.truth]
    _, snap = engine.step(frame, Telemetry(time=0.0, position=(0.0, 0.0)), marks)
    assert [s.target_id for s in snap.targets] == ids  # marked in truth order: the same ids


def test_palette_is_the_console_palette():
    from gcs.console import render

    assert render.target_colour(3) == target_colour(3)
    assert target_colour_unit(3) == tuple(c / 255 for c in target_colour(3))


@pytest.mark.timeout(600)
def test_paper_single_png_is_drawn_with_the_target_id_1(tmp_path: Path, capsys):
    png = tmp_path / "single.png"
    assert main(["experiment", "paper-single", "--observer", "truth", "--png", str(png)]) == 0
    assert png.exists()
    out = capsys.readouterr().out
    assert f"figure: {png}" in out
    assert "reorders: times the planned visiting order changed" in out
