"""The tracker's patch work on two threads gives the figures of one thread, bit for bit.

The benchmark's per-sequence figures are kept exactly when the tracker gets faster, so the
threads (`pipeline.patch_workers`) must change nothing: not for one target (its scale stack
split, its training overlapped with the scale step), not for two (chunks of one patch, where
numpy's einsum sums in another order), not for several.
"""

from __future__ import annotations

import threading

import pytest

from pipeline.kcf import KCFParams, KCFTracker
from pipeline.patch_workers import map_chunks, run_both
from pipeline.tracking import MultiTargetTracker
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene


def _scene(targets: int, frames: int) -> list:
    spec = load_scenario("paper-multi").replace(width=320, height=240).with_target_count(targets)
    scene = SyntheticScene(spec, seed=3)
    return [scene.frame(i) for i in range(frames)]


@pytest.mark.parametrize("targets", [2, 3, 6])
def test_multi_target_tracks_are_the_same_on_one_and_two_workers(targets: int) -> None:
    frames = _scene(targets, 12)
    runs = []
    for workers in (1, 2):
        tracker = MultiTargetTracker(KCFParams(workers=workers))
        for t in frames[0].truth:
            tracker.add(frames[0].image, t.box)
        runs.append([tracker.update(f.image) for f in frames[1:]])
    assert runs[0] == runs[1]


def test_a_single_target_tracks_the_same_on_one_and_two_workers() -> None:
    frames = _scene(1, 15)
    runs = []
    for workers in (1, 2):
        tracker = KCFTracker(KCFParams(workers=workers))
        tracker.init(frames[0].image, frames[0].truth[0].box.as_tuple())
        runs.append([(tracker.update(f.image), tracker.peak, tracker.psr) for f in frames[1:]])
    assert runs[0] == runs[1]


def test_chunks_cover_every_item_in_order_and_run_beside_the_caller() -> None:
    items = list(range(7))
    threads: set[int] = set()

    def copy(chunk: list[int]) -> list[int]:
        threads.add(threading.get_ident())
        return list(chunk)

    parts = map_chunks(copy, items, workers=2)
    assert [i for part in parts for i in part] == items
    assert len(parts) == 2
    assert len(threads) == 2
    assert map_chunks(copy, items, workers=1) == [items]
    assert run_both(lambda: "a", lambda: threading.get_ident(), 2)[1] != threading.get_ident()
    assert run_both(lambda: "a", lambda: threading.get_ident(), 1) == ("a", threading.get_ident())
