"""Tour stability: how often the planned visiting order changes, and how often it flip-flops.

An operator cannot follow a plan that reorders every second, and a vehicle should not fly one. A
*change* is a new relative order of the targets the old and new plans share (a target visited,
added or dropped is not a change by itself); a *flip-flop* is a change back to an order that was
left less than `FLIP_WINDOW_S` (5 s) before: [1, 6, 3, 4] -> [1, 3, 6, 4] -> [1, 6, 3, 4].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

FLIP_WINDOW_S = 5.0


def order_words(order: Sequence[int]) -> str:
    """A visiting order as every face prints it, "3 → 2 → 4": the events pane and the plan pane
    must not show one order in two notations."""
    return " → ".join(str(i) for i in order)


@dataclass(frozen=True)
class Stability:
    """What the order log counted: changes, flip-flops, and over how many seconds."""

    changes: int
    flip_flops: int
    seconds: float

    @property
    def changes_per_min(self) -> float:
        return 60.0 * self.changes / self.seconds if self.seconds > 0 else 0.0

    @property
    def flip_flops_per_min(self) -> float:
        return 60.0 * self.flip_flops / self.seconds if self.seconds > 0 else 0.0


def _common(a: Sequence[int], b: Sequence[int]) -> tuple[int, ...]:
    """`a` restricted to the targets `b` also has, in `a`'s order."""
    keep = set(b)
    return tuple(t for t in a if t in keep)


class OrderLog:
    """Fed the planned order at every step; counts changes and flip-flops as they happen."""

    def __init__(self, window_s: float = FLIP_WINDOW_S) -> None:
        self.window_s = window_s
        self._order: tuple[int, ...] | None = None
        self._left: list[tuple[float, tuple[int, ...]]] = []  # (time left, order) within window
        self._first: float | None = None
        self._last = 0.0
        self.changes = 0
        self.flip_flops = 0

    def observe(self, t: float, order: Sequence[int]) -> bool:
        """Log the order planned at time t; True if it flip-flopped back."""
        order = tuple(order)
        if self._first is None:
            self._first = t
        self._last = t
        if self._order is None or not order:
            self._order = order or self._order
            return False
        old = self._order
        self._order = order
        if _common(old, order) == _common(order, old):
            return False  # the same order over what both share: a visit, an addition, a drop
        self.changes += 1
        self._left = [(s, o) for s, o in self._left if t - s < self.window_s]
        back = self.left_recently(order, t)
        self._left.append((t, old))
        self.flip_flops += back
        return back

    def left_recently(self, order: Sequence[int], t: float) -> bool:
        """True if going to `order` at time t would be a flip-flop: back to the relative order of
        (at least two) targets an order left less than the window before had. The re-plan policy
        asks it before it adopts an order (`ReplanPolicy.decide`'s `returning`)."""
        return any(
            t - s < self.window_s
            and len(_common(o, order)) > 1
            and _common(o, order) == _common(order, o)
            for s, o in self._left
        )

    @property
    def stats(self) -> Stability:
        span = self._last - self._first if self._first is not None else 0.0
        return Stability(self.changes, self.flip_flops, span)
