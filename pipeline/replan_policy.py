"""The re-plan policy: when to plan the tour again, and whether to fly the new plan.

A pure component of the engine: it reads plans and times and decides, it holds no state and
calls no solver. `trigger` says why a re-plan is due (something happened to a target, the period
ran out, or the planned intercepts drifted); `decide` compares the current order, costed afresh,
with the candidate the planner found and says whether to adopt it, with the reason. A new order
must buy time beyond the hysteresis (predictions wobble, and every switch turns the drone), and
within `commit_s` of the next intercept the drone keeps that target next.

Flapping. A claimed gain is the difference of two forecasts of the future, and it wobbles as the
forecasts are redone: a tour that switches on every wobble goes [1, 6, 3, 4] -> [1, 3, 6, 4] and
back within a second or two, which an operator cannot follow. The wobble is measured
(`HomeNoise`: how far the flown order's predicted home time moves from one re-plan to the next,
a running scale that one jump cannot dominate), and two kinds of switch must beat a multiple of
it besides the hysteresis:
- a *return* to an order left less than the flip window before (a flip-flop, `pipeline.stability`):
  `return_noise` x the noise; the evidence for leaving it was as strong a moment ago;
- a change *behind the next target* (the same target next, another order after it):
  `tail_noise` x the noise. Guidance flies only to the next target, so such a change alters
  nothing the drone does until that catch, when the tour is planned again anyway; waiting for it
  costs no flight time, and showing every wobble of the later order costs the operator's trust.
New orders with another next target keep the plain hysteresis: asking them to beat the noise too
lost mission time (the noise is largest while the filters settle, when the first plans most need
changing).

Claims. The gain is what the engine tells the operator, so it is said as what it is: the
forecast's figure with the forecast's noise beside it ("re-planned: ..., forecast 3.2 ± 1.5 s
quicker", `gain_words`; ± `gain_band` x the home-time noise, and at least the jump the flown
order's forecast has just made, which a gain that rests on it inherits: on SDD gates_video5 a
48 s jump of the flown order made a "39.1 s quicker" that was 1.5 s slower on the true future).
It is not a promise: the new order is the one that looks best on noisy forecasts, so its gain is
biased upwards (costed on the true future, synthetic seeds 0-19 claimed 11.6 s a switch on
average and gained 3.8 s). It is claimed
only against an order that knew the targets' motion. The first order is planned on
the first fixes, before the filters have a velocity (`Prediction.has_velocity`); costed on the
velocities known a moment later it looks far slower than it is, as it was chosen as if nobody
moved: on SDD hyang_video13 the first re-plan claimed 71.7 s in a 21 s mission, where on the
true future the order left was 0.2 s *quicker*. Against such an order the decision is the same,
but no gain is claimed (`informed=False`).
"""

from __future__ import annotations

import math
from collections.abc import Set
from dataclasses import dataclass, replace

import numpy as np

from pipeline.planner import Plan

# Why an adopted order claims no gain: the order it replaces was chosen as if nobody moved.
UNINFORMED = "the order before was planned without velocities"


def gain_words(gain_s: float, band_s: float) -> str:
    """A claimed gain as every face prints it, "forecast 3.2 ± 1.5 s quicker": the forecast's
    figure and its noise, never a bare "3.2 s quicker" that reads as a fact. No band before the
    noise has been measured (`band_s` 0)."""
    band = f" ± {band_s:.1f}" if band_s > 0 else ""
    return f"forecast {gain_s:.1f}{band} s quicker"


@dataclass(frozen=True)
class ReplanConfig:
    """The engine's re-plan settings (same names, without the `replan_` prefix). Seconds, m."""

    period: float = 1.0  # re-plan at least this often while flying
    drift: float = 5.0  # re-plan when a planned intercept point moved this far ...
    min_interval: float = 0.25  # ... but no more often than this
    hysteresis_ratio: float = 0.02  # switch order only if the new plan is this much quicker ...
    hysteresis_s: float = 0.2  # ... and by at least this many seconds
    commit_s: float = 3.0  # within this long of the next intercept, keep that target next
    return_noise: float = 0.0  # a return to a recently left order beats this x the noise ...
    tail_noise: float = 0.0  # ... a change behind the next target this x the noise ...
    noise_memory: float = 0.3  # ... the newest move's weight in the noise's running mean square ...
    noise_clip: float = 3.0  # ... each move counted at most this x the noise so far ...
    noise_floor: float = 1.0  # ... or this many seconds, whichever is more
    gain_band: float = 2.0  # a claimed gain is told ± this x the noise


@dataclass(frozen=True)
class Decision:
    """Whether to fly the candidate plan, why, and the time it saves over the current order."""

    adopt: bool
    reason: str
    gain_s: float | None  # current minus candidate mission time; None when not comparable
    band_s: float = 0.0  # the gain's uncertainty as told, s (`ReplanPolicy.decide`)


@dataclass(frozen=True)
class HomeNoise:
    """How far the flown order's predicted home time moves between re-plans (its noise).

    Flying, a perfect forecast keeps the absolute home time where it was; holding (idle, held),
    the time from now until home. Each re-plan folds the move d since the last one into a running
    mean square while the order is the one anchored (less the targets visited or dropped since); a
    new order, or flying after holding, re-anchors. The move is clipped first (a Huber-like robust
    scale):

        m <- (1 - w) m + w min(|d|, b)^2,   b = c max(sqrt(m), f)

    (w the memory, c the clip, f the floor). A jump in the forecast (a target that stopped, the
    velocities arriving) is news, not wobble: unclipped, one 17 s jump set the noise to 7.9 s on
    synthetic seed 56, and going back to an order 11.8 s quicker was refused as noise (2 x 7.9 s)
    for seconds; clipped, one move raises the noise at most sqrt(1 - w + w c^2) times (1.8x), and
    only moves that keep coming raise it far.
    """

    mean_square: float = 0.0
    order: tuple[int, ...] = ()
    home: float | None = None  # the anchored plan's home time (flying) or time to home (holding)
    flying: bool = False
    jump: float = 0.0  # the newest move in full (|d|, s), until the next anchor

    @property
    def rms(self) -> float:
        return math.sqrt(self.mean_square)

    def observe(self, current: Plan, now: float, flying: bool, cfg: ReplanConfig) -> HomeNoise:
        """Fold in how far `current` (the anchored order costed at `now`) has moved (`cfg`'s
        noise_memory, noise_clip and noise_floor)."""
        value = current.home_time - (0.0 if flying else now)
        kept = set(current.order)
        same = current.order == tuple(t for t in self.order if t in kept)
        if self.home is None or flying != self.flying or not same or not math.isfinite(value):
            return self
        jump = abs(value - self.home)
        move = min(jump, cfg.noise_clip * max(self.rms, cfg.noise_floor))
        w = cfg.noise_memory
        return replace(self, mean_square=(1.0 - w) * self.mean_square + w * move * move, jump=jump)

    def anchor(self, plan: Plan, now: float, flying: bool) -> HomeNoise:
        """Measure the next move from `plan`, the one flown from `now`."""
        value = plan.home_time - (0.0 if flying else now)
        home = value if math.isfinite(value) else None
        return replace(self, order=plan.order, home=home, flying=flying, jump=0.0)


class ReplanPolicy:
    """When to re-plan and whether a new plan replaces the current one."""

    def __init__(self, config: ReplanConfig | None = None) -> None:
        self.config = config or ReplanConfig()

    def trigger(
        self,
        now: float,
        planned_at: float,
        flown: Plan | None,
        current: Plan | None,
        pending: str | None,
    ) -> str | None:
        """Why to re-plan at `now` (None: keep the current order).

        `flown` is the plan as last adopted or costed, `current` the same order costed at `now`,
        `pending` the first reason something happened since the last re-plan (a target added,
        visited, lost too long ...).
        """
        if pending is not None:
            return pending
        if current is None or flown is None:
            return "first plan"
        cfg, since = self.config, now - planned_at
        if since >= cfg.period:
            return "periodic"
        if not math.isfinite(current.home_time):
            # the flown order's chain broke (a target on it can no longer be caught in that order):
            # its intercepts stop short of the order, so it cannot be flown or shown for a moment
            return "flown order no longer gets home"
        if since >= cfg.min_interval and drift(flown, current) > cfg.drift:
            return "prediction drift"
        return None

    def decide(
        self,
        now: float,
        current: Plan | None,
        candidate: Plan,
        target_ids: Set[int],
        *,
        noise: float = 0.0,
        jump: float = 0.0,
        returning: bool = False,
        informed: bool = True,
    ) -> Decision:
        """Adopt `candidate` over `current` (the flown order costed at `now`) or keep the latter.

        The two compare only when the current order covers the same targets (`target_ids`, the
        ones planned for) and still gets home; otherwise the candidate is taken as it is.
        `noise` is the flown plan's home-time noise (`HomeNoise.rms`, s), `jump` its newest move
        in full (`HomeNoise.jump`: only the claim's band uses it); `returning` says the
        candidate goes back to an order left less than the flip window before; `informed=False`
        says the current order was last planned or kept before every target had a velocity, so
        the decision claims no gain (and adopting says so).
        """
        decision = self._decide(now, current, candidate, target_ids, noise, returning)
        if decision.gain_s is None:
            return decision
        if not informed:
            return Decision(decision.adopt, UNINFORMED if decision.adopt else decision.reason, None)
        # told ± max(gain_band x noise, jump): a gain that rests on a fresh jump is as unsure
        return replace(decision, band_s=max(self.config.gain_band * noise, jump))

    def _decide(
        self,
        now: float,
        current: Plan | None,
        candidate: Plan,
        target_ids: Set[int],
        noise: float,
        returning: bool,
    ) -> Decision:
        comparable = (
            current is not None
            and set(current.order) | set(current.unreachable) == target_ids
            and math.isfinite(current.home_time)
        )
        if current is None or not comparable:
            return Decision(True, "no current plan to compare with", None)
        if not set(current.order) <= set(candidate.order):  # the planner's `_flyable` left some out
            return Decision(False, "the new order leaves out targets the flown one catches", None)
        cfg = self.config
        gain = current.home_time - candidate.home_time
        # Hysteresis: the gain must beat max(h_s, h_ratio * time left on the current plan), and
        # k * noise for a return (k = return_noise) or a change behind the next target (tail_noise)
        threshold = max(cfg.hysteresis_s, cfg.hysteresis_ratio * (current.home_time - now))
        behind = bool(current.order and candidate.order) and current.order[0] == candidate.order[0]
        k = max(cfg.return_noise if returning else 0.0, cfg.tail_noise if behind else 0.0)
        limit = max(threshold, k * noise)
        if not gain > limit:
            why = f"forecast {gain:.2f} s quicker, not more than {limit:.2f} s"
            return Decision(False, why + (" (forecast noise)" if limit > threshold else ""), gain)
        if self._committed(now, current, candidate):
            return Decision(False, "about to catch the next target", gain)
        return Decision(True, f"forecast {gain:.2f} s quicker", gain)

    def _committed(self, now: float, current: Plan, candidate: Plan) -> bool:
        """True when the drone is about to catch the current next target and the candidate
        would turn it away: predictions wobble most at short range, where turning costs most."""
        if not current.order or not candidate.order or current.order[0] == candidate.order[0]:
            return False
        return current.intercept_times[0] - now < self.config.commit_s


def drift(old: Plan, new: Plan) -> float:
    """Largest move of a planned intercept point between two costings of the same order."""
    if old.order != new.order or not old.order:
        return math.inf if old.order != new.order else 0.0
    return max(
        float(np.hypot(*(np.asarray(a) - np.asarray(b))))
        for a, b in zip(old.intercept_points, new.intercept_points, strict=True)
    )
