"""The re-plan policy: when to plan the tour again, and whether to fly the new plan.

A pure component of the engine: it reads plans and times and decides, it holds no state and
calls no solver. `trigger` says why a re-plan is due (something happened to a target, the period
ran out, or the planned intercepts drifted); `decide` compares the current order, costed afresh,
with the candidate the planner found and says whether to adopt it, with the reason. A new order
must buy time beyond the hysteresis (predictions wobble, and every switch turns the drone), and
within `commit_s` of the next intercept the drone keeps that target next.
"""

from __future__ import annotations

import math
from collections.abc import Set
from dataclasses import dataclass

import numpy as np

from pipeline.planner import Plan


@dataclass(frozen=True)
class ReplanConfig:
    """The engine's re-plan settings (same names, without the `replan_` prefix). Seconds, m."""

    period: float = 1.0  # re-plan at least this often while flying
    drift: float = 5.0  # re-plan when a planned intercept point moved this far ...
    min_interval: float = 0.25  # ... but no more often than this
    hysteresis_ratio: float = 0.02  # switch order only if the new plan is this much quicker ...
    hysteresis_s: float = 0.2  # ... and by at least this many seconds
    commit_s: float = 3.0  # within this long of the next intercept, keep that target next


@dataclass(frozen=True)
class Decision:
    """Whether to fly the candidate plan, why, and the time it saves over the current order."""

    adopt: bool
    reason: str
    gain_s: float | None  # current minus candidate mission time; None when not comparable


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
        if since >= cfg.min_interval and drift(flown, current) > cfg.drift:
            return "prediction drift"
        return None

    def decide(
        self, now: float, current: Plan | None, candidate: Plan, target_ids: Set[int]
    ) -> Decision:
        """Adopt `candidate` over `current` (the flown order costed at `now`) or keep the latter.

        The two compare only when the current order covers the same targets (`target_ids`, the
        ones planned for) and still gets home; otherwise the candidate is taken as it is.
        """
        comparable = (
            current is not None
            and set(current.order) | set(current.unreachable) == target_ids
            and math.isfinite(current.home_time)
        )
        if current is None or not comparable:
            return Decision(True, "no current plan to compare with", None)
        cfg = self.config
        gain = current.home_time - candidate.home_time
        # Hysteresis: the gain must beat max(h_s, h_ratio * time left on the current plan).
        threshold = max(cfg.hysteresis_s, cfg.hysteresis_ratio * (current.home_time - now))
        if not gain > threshold:
            return Decision(False, f"{gain:.2f} s quicker, not more than {threshold:.2f} s", gain)
        if self._committed(now, current, candidate):
            return Decision(False, "about to catch the next target", gain)
        return Decision(True, f"{gain:.2f} s quicker", gain)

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
