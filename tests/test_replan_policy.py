"""The re-plan policy on hand-made plans: when a re-plan is due, and when a new order is flown."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pipeline.planner import Plan
from pipeline.replan_policy import (
    UNINFORMED,
    HomeNoise,
    ReplanConfig,
    ReplanPolicy,
    drift,
    gain_words,
)

POLICY = ReplanPolicy(ReplanConfig(period=1.0, drift=5.0, min_interval=0.25, commit_s=3.0))
HALF = ReplanConfig(noise_memory=0.5)  # the noise's newest move weighted 1/2


def plan(order: tuple[int, ...], home_time: float, first_eta: float = 20.0, shift=0.0) -> Plan:
    """A tour visiting `order` with its first intercept at `first_eta`, home at `home_time`."""
    times = tuple(first_eta + 5.0 * k for k in range(len(order)))
    points = tuple(np.array([10.0 * k + shift, 0.0]) for k in range(len(order)))
    return Plan(order, times, points, (), home_time, 100.0, 0.0)


def test_a_re_plan_is_due_on_news_first_then_on_the_period_then_on_drift() -> None:
    flown = plan((1, 2), 40.0)
    assert POLICY.trigger(0.0, -math.inf, None, None, None) == "first plan"
    assert POLICY.trigger(0.5, 0.0, flown, flown, "target 3 added") == "target 3 added"
    assert POLICY.trigger(1.0, 0.0, flown, flown, None) == "periodic"
    assert POLICY.trigger(0.5, 0.0, flown, flown, None) is None
    moved = plan((1, 2), 40.0, shift=6.0)
    assert drift(flown, moved) == 6.0
    assert POLICY.trigger(0.5, 0.0, flown, moved, None) == "prediction drift"
    assert POLICY.trigger(0.1, 0.0, flown, moved, None) is None  # too soon after the last one


def test_a_flown_order_whose_chain_broke_is_re_planned_at_once() -> None:
    # costed again, the order's chain stops at its second target (no intercept in that order):
    # fewer intercepts than targets and no home time. Kept even for the min interval, the engine's
    # snapshot looked up an intercept that is not there (IndexError on an SDD 15 s window).
    flown = plan((1, 2, 3), 40.0)
    broken = Plan((1, 2, 3), (20.0,), (np.array([0.0, 0.0]),), (), math.inf, math.inf, 0.0)
    assert POLICY.trigger(0.1, 0.0, flown, broken, None) == "flown order no longer gets home"
    assert POLICY.trigger(1.0, 0.0, flown, broken, None) == "periodic"
    candidate = plan((1, 3, 2), 45.0)
    assert POLICY.decide(0.1, broken, candidate, {1, 2, 3}).adopt


def test_a_new_order_that_leaves_out_a_target_the_flown_one_catches_is_not_flown() -> None:
    # the planner leaves out a target its chain breaks at (`_flyable`): quicker, as it visits
    # fewer, but the flown order still catches every target
    current = plan((1, 2, 3), 40.0)
    fewer = Plan((1, 2), (20.0, 25.0), (np.zeros(2), np.zeros(2)), (3,), 30.0, 80.0, 0.0)
    keep = POLICY.decide(0.0, current, fewer, {1, 2, 3})
    assert not keep.adopt
    assert keep.reason == "the new order leaves out targets the flown one catches"


def test_a_new_order_is_flown_only_when_it_buys_more_than_the_hysteresis() -> None:
    current = plan((1, 2), 40.0)
    ids = {1, 2}
    # 2 % of the 40 s left is 0.8 s: 0.5 s quicker is not enough, 1.5 s is.
    keep = POLICY.decide(0.0, current, plan((2, 1), 39.5), ids)
    assert (keep.adopt, keep.gain_s) == (False, 0.5)
    assert "not more than 0.80 s" in keep.reason
    take = POLICY.decide(0.0, current, plan((2, 1), 38.5), ids)
    assert (take.adopt, take.gain_s) == (True, 1.5)


def test_no_gain_is_claimed_against_an_order_planned_without_velocities() -> None:
    # the first order is planned on each target's first fix: costed on the velocities known a
    # moment later it looks far slower than the new order, a gain no re-plan bought
    current, ids = plan((1, 2), 100.0), {1, 2}
    take = POLICY.decide(0.0, current, plan((2, 1), 35.0), ids, informed=False)
    assert (take.adopt, take.gain_s, take.reason) == (True, None, UNINFORMED)
    # ... the same decision as against an informed order, which claims its gain
    assert POLICY.decide(0.0, current, plan((2, 1), 35.0), ids).gain_s == 65.0
    keep = POLICY.decide(0.0, plan((1, 2), 40.0), plan((2, 1), 39.5), ids, informed=False)
    assert (keep.adopt, keep.gain_s) == (False, None)
    assert "not more than 0.80 s" in keep.reason  # why it was kept, as before


def test_close_to_the_next_intercept_the_drone_keeps_that_target_next() -> None:
    current = plan((1, 2), 40.0, first_eta=2.0)  # target 1 is caught in 2 s
    turn_away = POLICY.decide(0.0, current, plan((2, 1), 30.0), {1, 2})
    assert not turn_away.adopt
    assert turn_away.reason == "about to catch the next target"
    same_next = POLICY.decide(0.0, current, plan((1, 2), 30.0), {1, 2})
    assert same_next.adopt


def test_a_plan_over_other_targets_or_that_never_gets_home_is_not_compared() -> None:
    for current in (None, plan((1,), 40.0), plan((1, 2), math.inf)):
        decision = POLICY.decide(0.0, current, plan((2, 1), 45.0), {1, 2})
        assert decision.adopt
        assert decision.gain_s is None


def _wobbling() -> HomeNoise:
    """The noise of a flown order whose predicted home time went 40, 43, 39, 42 s."""
    noise = HomeNoise().anchor(plan((1, 2, 3), 40.0), 0.0, flying=True)
    for t, home in ((1.0, 43.0), (2.0, 39.0), (3.0, 42.0)):
        current = plan((1, 2, 3), home)
        noise = noise.observe(current, t, True, HALF).anchor(current, t, True)
    return noise


def test_a_return_within_the_forecasts_noise_is_not_flown() -> None:
    noise = _wobbling().rms
    assert noise > 2.0
    noisy = ReplanPolicy(ReplanConfig(return_noise=1.0))
    current, ids = plan((1, 2, 3), 42.0), {1, 2, 3}
    claim = plan((2, 1, 3), 40.5)  # 1.5 s quicker: more than the 2 % hysteresis, not the noise
    assert POLICY.decide(3.0, current, claim, ids, noise=noise, returning=True).adopt  # off
    kept = noisy.decide(3.0, current, claim, ids, noise=noise, returning=True)
    assert not kept.adopt
    assert kept.reason.endswith("(forecast noise)")
    assert noisy.decide(3.0, current, claim, ids, noise=noise, returning=False).adopt  # new order
    assert noisy.decide(3.0, current, plan((2, 1, 3), 35.0), ids, noise=noise, returning=True).adopt


def test_a_change_behind_the_next_target_must_beat_the_noise() -> None:
    noise = _wobbling().rms
    policy = ReplanPolicy(ReplanConfig(tail_noise=1.0))
    current, ids = plan((1, 2, 3), 42.0), {1, 2, 3}
    behind = policy.decide(3.0, current, plan((1, 3, 2), 40.5), ids, noise=noise)
    assert not behind.adopt  # the same target next: the drone flies the same until that catch
    assert policy.decide(3.0, current, plan((2, 1, 3), 40.5), ids, noise=noise).adopt
    assert policy.decide(3.0, current, plan((1, 3, 2), 35.0), ids, noise=noise).adopt


def test_the_home_time_noise_counts_only_moves_of_the_same_order() -> None:
    noise = HomeNoise().anchor(plan((1, 2, 3), 40.0), 0.0, flying=True)
    visited = noise.observe(plan((2, 3), 41.0), 1.0, True, HALF)  # 1 visited: the same tour
    assert visited.rms == pytest.approx(math.sqrt(0.5))
    other = noise.observe(plan((3, 2, 1), 50.0), 1.0, True, HALF)  # another order: no measure
    assert other.rms == 0.0
    # holding at home, the time to home is what a perfect forecast keeps
    idle = HomeNoise().anchor(plan((1, 2), 40.0), 0.0, flying=False)
    assert idle.observe(plan((1, 2), 41.0), 1.0, False, HALF).rms == 0.0


def _seed56(cfg: ReplanConfig) -> HomeNoise:
    """Synthetic seed 56's flown order: its home time wobbled by about 0.5 s, then jumped 17 s
    (a target turned)."""
    noise = HomeNoise().anchor(plan((2, 1), 31.0), 0.0, flying=True)
    for t, home in ((1.0, 31.5), (2.0, 31.0), (3.0, 31.6), (4.0, 48.6)):
        current = plan((2, 1), home)
        noise = noise.observe(current, t, True, cfg).anchor(current, t, True)
    return noise


def test_one_jump_of_the_forecast_cannot_dominate_the_noise() -> None:
    cfg = ReplanConfig(return_noise=3.0)  # memory 0.3, clip 3, floor 1 s
    clipped = _seed56(cfg)
    counted = _seed56(dataclasses.replace(cfg, noise_clip=math.inf))  # the jump in full
    assert clipped.rms < 2.0 < 9.0 < counted.rms
    # going back to the order left, 11.8 s quicker: news, not wobble; refused as noise before
    back = (4.0, plan((1, 2), 48.6), plan((2, 1), 36.8), {1, 2})
    assert ReplanPolicy(cfg).decide(*back, noise=clipped.rms, returning=True).adopt
    refused = ReplanPolicy(cfg).decide(*back, noise=counted.rms, returning=True)
    assert refused.reason.endswith("(forecast noise)")
    # ... while moves that keep coming are the noise: it grows to their size
    noise = clipped
    for k in range(8):
        current = plan((2, 1), 48.6 + (10.0 if k % 2 == 0 else 0.0))
        noise = noise.observe(current, 5.0 + k, True, cfg).anchor(current, 5.0 + k, True)
    assert 8.0 < noise.rms <= 10.0


def test_a_claimed_gain_is_told_with_the_noise_it_was_judged_against() -> None:
    policy = ReplanPolicy(ReplanConfig(gain_band=2.0))
    current, ids = plan((1, 2), 40.0), {1, 2}
    take = policy.decide(0.0, current, plan((2, 1), 35.0), ids, noise=1.5)
    assert (take.adopt, take.gain_s, take.band_s) == (True, 5.0, 3.0)
    assert gain_words(take.gain_s, take.band_s) == "forecast 5.0 ± 3.0 s quicker"
    assert gain_words(5.0, 0.0) == "forecast 5.0 s quicker"  # no noise measured yet
    blind = policy.decide(0.0, current, plan((2, 1), 35.0), ids, noise=1.5, informed=False)
    assert (blind.gain_s, blind.band_s) == (None, 0.0)
    # a gain that rests on a jump the flown order's forecast has just made is as unsure as it
    anchored = HomeNoise().anchor(plan((1, 2), 28.0), 0.0, flying=True)
    jumped = anchored.observe(current, 1.0, True, ReplanConfig())  # 28 -> 40 s home
    assert jumped.jump == 12.0
    assert jumped.anchor(current, 1.0, True).jump == 0.0  # until the next move is measured
    told = policy.decide(1.0, current, plan((2, 1), 35.0), ids, noise=1.5, jump=jumped.jump)
    assert (told.adopt, told.band_s) == (True, 12.0)
