"""What every tour solver shares: the `Tour` result and validation of the two kinds of problem.

A static problem is a square matrix of non-negative finite distances, node 0 the start. A moving
target problem is a start point, a drone speed and the targets' (piecewise-linear) motion from
the start time; its cost is the chained-intercept mission time of `pipeline.intercept`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import ConfigError
from pipeline.intercept import SX, SY, check_speed, cv_knots, drone_state, position_at


@dataclass(frozen=True)
class Tour:
    """A closed tour: `order` visits every node once starting at node 0, `length` is its cost."""

    order: tuple[int, ...]
    length: float
    iterations: int = 0  # colony iterations run (0 for exact or trivial solutions)
    elapsed_s: float = 0.0


@dataclass(frozen=True)
class MovingTargets:
    """The drone (`pipeline.intercept.drone_state`: start, heading, home, acceleration), its speed
    and where the targets will be: knots of piecewise-linear motion (`pipeline.intercept`), times
    counted from the start time."""

    drone: np.ndarray  # (7,)
    speed: float
    knots: np.ndarray  # (K, 5) rows (t, x, y, vx, vy)
    first: np.ndarray  # (n + 1,) target j owns knot rows first[j] .. first[j + 1] - 1

    @classmethod
    def build(
        cls, start: np.ndarray, speed: float, positions: np.ndarray, velocities: np.ndarray
    ) -> MovingTargets:
        """Targets at constant velocity, at `positions` at the start time; the point drone."""
        return cls(drone_state(start), check_speed(speed), *cv_knots(positions, velocities))

    @property
    def start(self) -> np.ndarray:
        return self.drone[SX : SY + 1]

    @property
    def n(self) -> int:
        return len(self.first) - 1

    @property
    def positions(self) -> np.ndarray:
        """(n, 2) where the targets are at the start time."""
        at = [position_at(self.knots, self.first, j, 0.0) for j in range(self.n)]
        return np.array(at).reshape(-1, 2)


def check_matrix(dist: np.ndarray) -> np.ndarray:
    """A float64 copy of a square, finite, non-negative distance matrix, or a ConfigError."""
    d = np.asarray(dist, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] != d.shape[1]:
        raise ConfigError(f"a distance matrix must be square, got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise ConfigError("distance matrix entries must be finite (no NaN or inf)")
    if np.any(d < 0):
        raise ConfigError("distance matrix entries must be non-negative")
    return np.ascontiguousarray(d)


def tour_length(dist: np.ndarray, order: np.ndarray) -> float:
    """Length of the closed tour `order` on matrix `dist` (the return edge included)."""
    o = np.asarray(order, dtype=np.int64)
    if len(o) < 2:
        return 0.0
    return float(dist[o, np.roll(o, -1)].sum())


def rotate_to_zero(order: np.ndarray) -> tuple[int, ...]:
    """The same cyclic tour, listed from node 0."""
    o = np.asarray(order, dtype=np.int64)
    k = int(np.flatnonzero(o == 0)[0])
    return tuple(int(v) for v in np.roll(o, -k))
