"""Tour stability: order changes and flip-flops, as the engine counts them."""

from __future__ import annotations

import pytest

from pipeline.stability import OrderLog


def test_a_flip_flop_is_counted_when_the_order_returns() -> None:
    log = OrderLog()
    # the demo's events pane: [1, 6, 3, 4] -> [1, 3, 6, 4] -> back, within 1.6 s
    for t, order in [(20.0, (1, 6, 3, 4)), (20.8, (1, 3, 6, 4)), (22.1, (1, 6, 3, 4))]:
        log.observe(t, order)
    assert (log.changes, log.flip_flops) == (2, 1)
    assert log.observe(22.4, (1, 3, 6, 4))  # and back again
    assert log.stats.flip_flops == 2
    assert log.stats.changes_per_min == pytest.approx(60 * 3 / 2.4)


def test_visits_additions_and_slow_returns_are_not_flip_flops() -> None:
    log = OrderLog()
    log.observe(0.0, (1, 6, 3, 4))
    log.observe(1.0, (6, 3, 4))  # 1 visited: not a change
    log.observe(2.0, (6, 3, 9, 4))  # 9 added where it fits: not a change
    assert log.changes == 0
    log.observe(3.0, (3, 6, 9, 4))  # a change ...
    log.observe(9.0, (6, 3, 9, 4))  # ... and back, but 6 s after leaving it: not a flip-flop
    assert (log.changes, log.flip_flops) == (2, 0)


def test_a_return_to_a_recent_order_is_seen_before_it_is_made() -> None:
    log = OrderLog()
    log.observe(0.0, (1, 6, 3, 4))
    log.observe(1.0, (1, 3, 6, 4))
    assert log.left_recently((1, 6, 3, 4), 2.0)
    assert not log.left_recently((6, 1, 3, 4), 2.0)
    assert not log.left_recently((1, 6, 3, 4), 6.5)  # left 5.5 s before
