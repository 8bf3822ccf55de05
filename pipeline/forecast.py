"""Forecasts: what the engine tells the planner about where each target will be.

One engine, two forecasts. `KalmanForecast` is the flight one: the target's filtered position and
velocity, held (the paper's constant-velocity prediction).
`ClairvoyantForecast` knows a synthetic scene's true future: an upper bound for experiments
(what the best possible prediction would buy), never for flight.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pipeline.errors import ConfigError
from pipeline.motion import Motion
from pipeline.prediction import Prediction


class Forecast(Protocol):
    def motion(self, t: float, prediction: Prediction, truth_id: int | None) -> Motion:
        """Where the target will be from time t on, given its filter's belief at t and the scene's
        id for it (synthetic scenes only)."""
        ...


@dataclass(frozen=True)
class KalmanForecast:
    """The filter's position and velocity, held: p(u) = p + v (u - t).

    `use_velocity=False` costs every target where it is now (the paper's comparison drone).
    """

    use_velocity: bool = True

    def motion(self, t: float, prediction: Prediction, truth_id: int | None) -> Motion:
        v = prediction.velocity if self.use_velocity else np.zeros(2)
        return Motion.constant_velocity(t, prediction.position, v)


class ClairvoyantForecast:
    """The true future trajectory of every target: an upper bound for experiments, never flight.

    `tracks[i, k]` is truth target k's ground position at `times[i]` (a synthetic scene knows
    them all in advance); each target's motion is the polyline through them.
    """

    def __init__(self, times: np.ndarray, tracks: np.ndarray) -> None:
        self._motions = [Motion.through(times, tracks[:, k]) for k in range(tracks.shape[1])]

    def motion(self, t: float, prediction: Prediction, truth_id: int | None) -> Motion:
        if truth_id is None or not 0 <= truth_id < len(self._motions):
            raise ConfigError("the clairvoyant forecast needs targets bound to the scene's truth")
        return self._motions[truth_id]
