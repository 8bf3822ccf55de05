"""One Kalman filter per target (filterpy): where it is, how fast it goes, where it will be.

State X = (east, north, v_east, v_north) in ground metres, constant velocity driven by white-noise
acceleration. The paper's eq. 5 is the model X_k = A X_{k-1} + B U_{k-1}, Z_k = H X_k + V_k with
A = [[I, dt I], [0, I]] and B = [dt^2/2 I, dt I]^T, and its eq. 6 the prediction
X_{k+1,k} = A X_k, P_{k+1,k} = A P A^T + B Q B^T with Q = sigma_a^2 I the acceleration covariance.
Steps follow the frames' timestamps, so dt varies. The tracker's confidence scales the measurement
noise; innovations beyond a chi-square gate on the Mahalanobis distance are rejected as outliers;
without measurements the filter coasts with growing covariance and turns stale after a while.

Optionally (`imm_accel_stds`) an interacting multiple model runs several such filters with
different acceleration noise (a calm and a manoeuvring mode) and mixes them by how well each
explains the fixes: on real drone footage of people and cars that beats any single noise level
at every horizon (`uavgcs bench prediction`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import IMMEstimator, KalmanFilter

from pipeline.errors import ConfigError

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
_TIME_TOL = 1e-9  # timestamps this much in the past count as "now" (float round-off)


@dataclass(frozen=True)
class PredictorConfig:
    """Noise levels and limits in metres and seconds (or pixels and frames, consistently)."""

    # sigma_a, white-noise acceleration std in m/s^2 (eq. 6's Q). Targets that turn back at the
    # edge of the view or bounce off it manoeuvre hard: at 1.0 the filter's velocity lagged each
    # turn by seconds and the plan flapped with it; 3.0 gave the quickest missions over 200
    # monte-carlo scenes (5.0 no quicker, and worse against the comparison drone).
    accel_std: float = 3.0
    meas_std: float = 1.0  # measurement std in m at full tracker confidence
    init_speed_std: float = 5.0  # prior std of the velocity at the first sighting, m/s
    gate: float = 13.82  # chi-square threshold on the squared Mahalanobis distance (2 dof, 99.9%)
    stale_after_s: float = 3.0  # no accepted measurement for this long: the track is stale
    confidence_floor: float = 0.1  # confidence below this counts as this (noise at most 10x)
    max_rejects: int = 3  # this many gated measurements in a row: restart on the measurement
    imm_accel_stds: tuple[float, ...] = ()  # two or more: an IMM of CV modes (replaces accel_std)
    imm_stay: float = 0.9  # IMM chance of staying in a mode from one step to the next

    def __post_init__(self) -> None:
        for name in ("accel_std", "meas_std", "init_speed_std", "gate", "stale_after_s"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"predictor {name} must be positive and finite, got {v}")
        if not 0 < self.confidence_floor <= 1:
            raise ConfigError(f"confidence_floor must be in (0, 1], got {self.confidence_floor}")
        if self.max_rejects < 1:
            raise ConfigError(f"max_rejects must be at least 1, got {self.max_rejects}")
        if len(self.imm_accel_stds) == 1 or not all(
            a > 0 and math.isfinite(a) for a in self.imm_accel_stds
        ):
            raise ConfigError("imm_accel_stds needs two or more positive values (or none)")
        if not 0 < self.imm_stay < 1:
            raise ConfigError(f"imm_stay must be in (0, 1), got {self.imm_stay}")

    @property
    def mode_accel_stds(self) -> tuple[float, ...]:
        """Acceleration noise of each filter: the IMM modes, or the single filter's."""
        return self.imm_accel_stds or (self.accel_std,)


@dataclass(frozen=True)
class Prediction:
    """The filter's belief at `time`: mean position and velocity with the full 4x4 covariance."""

    position: np.ndarray  # (2,) east, north
    velocity: np.ndarray  # (2,)
    covariance: np.ndarray  # (4, 4) over (east, north, v_east, v_north)
    time: float
    stale: bool  # no accepted fix for longer than stale_after_s before `time`
    turn_rate: float = 0.0  # rad/s, counter-clockwise: the target's own turn (`pipeline.turning`)
    # False until the fixes since the filter (re)started outweigh its prior on the velocity (0,
    # `init_speed_std`): before, the velocity is mostly the prior's 0 (at 30 fixes/s, 1 % of a
    # target's speed after 2 fixes, 54 % after 8, the first that outweigh it): a plan on it knows
    # little of the motion
    has_velocity: bool = True

    @property
    def position_std(self) -> float:
        """Root of the mean positional variance: one number for "how sure"."""
        return math.sqrt(0.5 * (self.covariance[0, 0] + self.covariance[1, 1]))


def transition(dt: float) -> np.ndarray:
    """A in eq. 5: constant velocity over dt."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def process_noise(dt: float, accel_std: float) -> np.ndarray:
    """B Q B^T of eq. 6 with B = [dt^2/2 I, dt I]^T and Q = sigma_a^2 I."""
    B = np.array([[0.5 * dt * dt, 0.0], [0.0, 0.5 * dt * dt], [dt, 0.0], [0.0, dt]])
    return accel_std**2 * (B @ B.T)


@functools.lru_cache(maxsize=256)
def _step_matrices(dt: float, accel_std: float) -> tuple[np.ndarray, np.ndarray]:
    """eq. 5's A and eq. 6's B Q B^T for a step of dt, built once per (dt, sigma_a): a video's
    frames repeat a few intervals, and building them took a tenth of the engine's Kalman time.
    Read-only, as every filter shares them (filterpy only reads F and Q)."""
    F, Q = transition(dt), process_noise(dt, accel_std)
    F.flags.writeable = Q.flags.writeable = False
    return F, Q


def _inverse(S: np.ndarray) -> np.ndarray:
    """S^-1 for filterpy (its `inv` hook). x and y never mix in a single filter (A, Q, R and
    the first P are block-diagonal per axis), so S = H P H^T + R is diagonal, and its inverse
    is the reciprocals: the very numbers LAPACK returns for a diagonal 2x2, at a fraction of
    the cost. Anything else (an IMM's mixed covariance) goes to LAPACK."""
    if S.shape == (2, 2) and S[0, 1] == 0.0 and S[1, 0] == 0.0:
        return np.array([[1.0 / S[0, 0], 0.0], [0.0, 1.0 / S[1, 1]]])
    return np.linalg.inv(S)


def _mahalanobis2(innovation: np.ndarray, S: np.ndarray) -> float:
    """nu^T S^-1 nu; on a diagonal S as divisions, the numbers LAPACK's solve and the dot
    product give there (checked bit for bit on 200,000 random cases)."""
    if S[0, 1] == 0.0 and S[1, 0] == 0.0:
        n0, n1 = float(innovation[0]), float(innovation[1])
        return n0 * (n0 / float(S[0, 0])) + n1 * (n1 / float(S[1, 1]))
    return float(innovation @ np.linalg.solve(S, innovation))


class TargetPredictor:
    """Kalman filter of one target, fed tracker positions in ground metres."""

    def __init__(
        self,
        config: PredictorConfig,
        t0: float,
        position_m: np.ndarray,
        confidence: float | None = None,
    ) -> None:
        self.config = config
        z = _measurement(position_m)
        self._filters = [KalmanFilter(dim_x=4, dim_z=2) for _ in config.mode_accel_stds]
        for kf in self._filters:
            kf.H = _H.copy()
            kf.inv = _inverse
        self._imm: IMMEstimator | None = None
        self._t = _time(t0)
        self._restart(z, confidence)
        self._last_update = self._t

    def _restart(self, z: np.ndarray, confidence: float | None) -> None:
        """Start over at measurement z with no knowledge of the velocity."""
        c = self.config
        for kf in self._filters:
            kf.x = np.array([z[0], z[1], 0.0, 0.0])
            kf.P = np.diag([self._meas_var(confidence)] * 2 + [c.init_speed_std**2] * 2)
        self._has_velocity = False
        if len(self._filters) > 1:
            k = len(self._filters)
            M = np.full((k, k), (1.0 - c.imm_stay) / (k - 1))
            np.fill_diagonal(M, c.imm_stay)
            self._imm = IMMEstimator(self._filters, np.full(k, 1.0 / k), M)
        self._rejects = 0

    @property
    def _x(self) -> np.ndarray:
        return (self._imm or self._filters[0]).x.reshape(4)

    @property
    def _cov(self) -> np.ndarray:
        return (self._imm or self._filters[0]).P

    def _meas_var(self, confidence: float | None) -> float:
        """Measurement variance: sigma / confidence, so a doubtful fix counts for less."""
        c = self.config
        if confidence is None:
            return c.meas_std**2
        conf = float(confidence)
        if not math.isfinite(conf):
            raise ConfigError(f"tracker confidence must be finite, got {confidence}")
        return (c.meas_std / max(min(conf, 1.0), c.confidence_floor)) ** 2

    def _advance(self, t: float) -> None:
        dt = _time(t) - self._t
        if dt < -_TIME_TOL:
            raise ConfigError(f"time went backwards: {t} is before the filter's {self._t}")
        if dt > 0:
            for kf, a in zip(self._filters, self.config.mode_accel_stds, strict=True):
                kf.F, kf.Q = _step_matrices(dt, a)
            (self._imm or self._filters[0]).predict()
            self._t = float(t)

    def update(self, t: float, position_m: np.ndarray, confidence: float | None = None) -> bool:
        """Fold in a tracker fix at time t; False when it was gated as an outlier (then coasted).

        After `max_rejects` outliers in a row the target evidently moved unlike the model (or the
        track was re-acquired elsewhere), so the filter restarts on the new fix and returns True.
        """
        z = _measurement(position_m)
        self._advance(t)
        var = self._meas_var(confidence)
        R = np.array([[var, 0.0], [0.0, var]])
        innovation = z - _H @ self._x
        S = _H @ self._cov @ _H.T + R
        if _mahalanobis2(innovation, S) > self.config.gate:
            self._rejects += 1
            if self._rejects < self.config.max_rejects:
                return False
            self._restart(z, confidence)
        else:
            for kf in self._filters:
                kf.R = R
            (self._imm or self._filters[0]).update(z)
            self._rejects = 0
            # the fixes outweigh the prior: the velocity's variance is below half the prior's
            speed_var = 0.5 * (self._cov[2, 2] + self._cov[3, 3])
            self._has_velocity = bool(speed_var < 0.5 * self.config.init_speed_std**2)
        self._last_update = self._t
        return True

    def coast(self, t: float) -> None:
        """No fix at time t (target lost or occluded): predict only, the covariance grows."""
        self._advance(t)

    def predict(self, t: float) -> Prediction:
        """Belief at time t >= the filter's time (eq. 6), leaving the filter unchanged."""
        dt = _time(t) - self._t
        if dt < -_TIME_TOL:
            raise ConfigError(f"cannot predict back to {t}: the filter is at {self._t}")
        xs, Ps = [], []
        for kf, a in zip(self._filters, self.config.mode_accel_stds, strict=True):
            F, Q = _step_matrices(max(dt, 0.0), a)
            xs.append(F @ kf.x.reshape(4))
            Ps.append(F @ kf.P @ F.T + Q)
        x, P = xs[0], Ps[0]
        if self._imm is not None:  # moment-matched mixture of the modes' predictions
            weights = self._imm.mu
            x = sum(w * xi for w, xi in zip(weights, xs, strict=True))
            P = sum(
                w * (Pi + np.outer(xi - x, xi - x))
                for w, xi, Pi in zip(weights, xs, Ps, strict=True)
            )
        return Prediction(
            x[:2].copy(),
            x[2:].copy(),
            P,
            float(t),
            t - self._last_update > self.config.stale_after_s,
            has_velocity=self._has_velocity,
        )

    @property
    def time(self) -> float:
        return self._t

    @property
    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity at the filter's own time: `predict(time)` without its cost."""
        x = self._x
        return x[:2].copy(), x[2:].copy()

    @property
    def last_update_time(self) -> float:
        return self._last_update

    @property
    def stale(self) -> bool:
        """No accepted fix for longer than `stale_after_s` (at the filter's current time)."""
        return self._t - self._last_update > self.config.stale_after_s


def _measurement(position_m: np.ndarray) -> np.ndarray:
    z = np.asarray(position_m, dtype=np.float64).reshape(-1)
    if z.shape != (2,) or not (math.isfinite(z[0]) and math.isfinite(z[1])):
        raise ConfigError(f"a position fix must be two finite numbers, got {position_m!r}")
    return z


def _time(t: float) -> float:
    tf = float(t)
    if not math.isfinite(tf):
        raise ConfigError(f"time must be finite, got {t}")
    return tf
