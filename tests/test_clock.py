"""The mission clock on a hand-moved wall clock: when a time is due, how far a loop lags."""

from __future__ import annotations

import math
import threading

import pytest

from pipeline.clock import MissionClock


class Wall:
    """A wall clock the test moves."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_mission_time_is_due_at_rate_times_the_wall_clock_from_its_anchor() -> None:
    wall = Wall()
    clock = MissionClock(2.0, now=wall)
    assert clock.due_in(10.0) == 0.0  # the first time asked about anchors the clock: due now
    assert clock.due_in(11.0) == pytest.approx(0.5)  # one mission second is half a wall second
    wall.t += 0.5
    assert clock.due_in(11.0) == pytest.approx(0.0)
    assert clock.behind(10.5) == pytest.approx(0.5)  # the loop at 10.5 s lags by half a second
    assert clock.behind(11.5) == pytest.approx(-0.5)  # ... and at 11.5 s runs ahead


def test_a_restart_or_a_new_rate_resumes_from_where_the_loop_is() -> None:
    wall = Wall()
    clock = MissionClock(1.0, now=wall)
    clock.anchor(0.0)
    wall.t += 60.0  # paused for a minute
    assert clock.behind(1.0) == pytest.approx(59.0)
    clock.restart()
    assert clock.behind(1.0) == 0.0  # not anchored: nobody is behind
    clock.anchor(1.0)
    assert clock.due_in(2.0) == pytest.approx(1.0)
    clock.rate = 4.0
    clock.anchor(1.0)
    assert clock.due_in(2.0) == pytest.approx(0.25)


def test_as_fast_as_possible_never_waits_nor_lags() -> None:
    wall = Wall()
    for rate in (None, math.inf):
        clock = MissionClock(rate, now=wall)
        clock.anchor(0.0)
        wall.t += 10.0
        assert clock.due_in(1e6) <= 0.0
        assert clock.behind(0.0) == 0.0


def test_a_wait_ends_early_when_woken() -> None:
    wake = threading.Event()
    wake.set()
    clock = MissionClock(1.0)
    clock.anchor(0.0)
    clock.wait(3600.0, wake)  # an hour ahead, but the wake is already set: returns at once
    assert not wake.is_set()  # ... and is cleared for the next wait
