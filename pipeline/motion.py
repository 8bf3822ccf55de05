"""Where a target will be, as the planner costs it: a piecewise-linear trajectory in time.

The engine asks its forecast (`pipeline.forecast`) for one `Motion` per target and the planner
packs them into the knot arrays every solver shares (`pipeline.intercept`). A Kalman estimate is a
constant velocity (one knot); a synthetic scene's ground truth is a knot per frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba as nb
import numpy as np

from pipeline.errors import ConfigError
from pipeline.intercept import check_point, first_meet_dt, meet_dt, position_at, segment_at


@dataclass(frozen=True)
class Motion:
    """Knots (t, x, y, vx, vy) on the mission clock, t increasing: on [t_k, t_{k+1}) the target is
    at p_k + v_k (t - t_k); the first segment also holds before t_0 and the last for ever after."""

    knots: np.ndarray  # (K, 5)

    def __post_init__(self) -> None:
        k = self.knots
        if k.dtype != np.float64:
            k = np.asarray(k, dtype=np.float64)
            object.__setattr__(self, "knots", k)
        # a forecast builds one per target per frame: checked in one pass
        fault = _knot_fault(k) if k.ndim == 2 and k.shape[1] == 5 and len(k) else _NOT_FINITE
        if fault == _UNORDERED:
            raise ConfigError("motion knot times must increase")
        if fault == _NOT_FINITE:
            raise ConfigError("motion knots must be a finite (K, 5) array with K >= 1")

    @classmethod
    def constant_velocity(
        cls,
        t0: float,
        position: np.ndarray | Sequence[float],
        velocity: np.ndarray | Sequence[float],
    ) -> Motion:
        """p(t) = p0 + v (t - t0): one knot."""
        p = check_point(position, "target position")
        v = check_point(velocity, "target velocity")
        return cls(np.array([[t0, *p, *v]], dtype=np.float64))

    @classmethod
    def through(cls, times: np.ndarray, points: np.ndarray) -> Motion:
        """The polyline through (times[k], points[k]), standing still after the last point."""
        t = np.asarray(times, dtype=np.float64)
        p = np.asarray(points, dtype=np.float64).reshape(len(t), 2)
        return cls(_polyline(t, p))

    def at(self, t: float) -> np.ndarray:
        """Position at time t."""
        return np.array(position_at(self.knots, self._first, 0, float(t)))

    def velocity_at(self, t: float) -> np.ndarray:
        """Velocity at time t: that of the segment holding t."""
        return self.knots[segment_at(self.knots, self._first, 0, float(t)), 3:5].copy()

    @property
    def horizon(self) -> float:
        """The last time the motion says anything about: its last knot's, after which a polyline
        only stands still (`through`); a single knot holds its velocity for ever (inf)."""
        return float(self.knots[-1, 0]) if len(self.knots) > 1 else math.inf

    def first_meet(self, t: float, drone: np.ndarray, speed: float, radius: float = 0.0) -> float:
        """Seconds from t until the drone can first come within `radius` of the target (inf:
        never), exact however fast single segments are (`first_meet_dt`); `meet` is the solvers'
        quicker bisection."""
        return float(
            first_meet_dt(self.knots, self._first, 0, float(t), drone[0], drone[1], speed, radius)
        )

    def meet(self, t: float, drone: np.ndarray, speed: float) -> float:
        """Seconds from t until a drone at `drone` flying at `speed` first meets the target (inf:
        never), by the solvers' own intercept (`meet_dt`)."""
        return float(meet_dt(self.knots, self._first, 0, float(t), drone[0], drone[1], speed))

    @property
    def _first(self) -> np.ndarray:
        return np.array([0, len(self.knots)], dtype=np.int64)


_UNORDERED, _NOT_FINITE = 1, 2


@nb.njit(cache=True, nogil=True)
def _knot_fault(knots: np.ndarray) -> int:
    """0 for well-formed knots, else what is wrong: times not increasing, or a value not finite."""
    for i in range(1, knots.shape[0]):
        if knots[i, 0] <= knots[i - 1, 0]:
            return _UNORDERED
    for i in range(knots.shape[0]):
        for j in range(5):
            if not math.isfinite(knots[i, j]):
                return _NOT_FINITE
    return 0


@nb.njit(
    cache=True, nogil=True, error_model="numpy"
)  # equal times give inf, which the check reports
def _polyline(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Knots through (t_k, p_k): v_k = (p_{k+1} - p_k) / (t_{k+1} - t_k), the last one at rest."""
    n = t.shape[0]
    knots = np.zeros((n, 5))
    for k in range(n):
        knots[k, 0], knots[k, 1], knots[k, 2] = t[k], p[k, 0], p[k, 1]
        if k + 1 < n:
            dt = t[k + 1] - t[k]
            knots[k, 3] = (p[k + 1, 0] - p[k, 0]) / dt
            knots[k, 4] = (p[k + 1, 1] - p[k, 1]) / dt
    return knots


def pack(motions: Sequence[Motion], t0: float) -> tuple[np.ndarray, np.ndarray]:
    """The solvers' knot arrays for `motions`, times counted from t0."""
    if not motions:
        return np.zeros((0, 5)), np.zeros(1, dtype=np.int64)
    knots = np.concatenate([m.knots for m in motions])
    knots[:, 0] -= t0
    first = np.zeros(len(motions) + 1, dtype=np.int64)
    first[1:] = np.cumsum([len(m.knots) for m in motions])
    return np.ascontiguousarray(knots), first
