"""A track's own motion model in the image: where the correlation filter should look next.

The paper's constant-velocity Kalman filter (eq. 5-6), in pixels and frames rather than metres
and seconds: state X = (cx, cy, vx, vy) of the box centre, X_{k+1,k} = A X_k and
P_{k+1,k} = A P A^T + B Q B^T with dt = 1 frame. The tracker keeps it inside itself (the mission
engine's filter lives in ground metres, on the other side of the georeference) so that each
frame's search is centred on the prediction and sized by its covariance, and so that a
re-detection is accepted only where the motion says the target can be.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.prediction import process_noise, transition

_A = transition(1.0)  # eq. 5's A for one frame
_H = np.eye(2, 4)  # the filter measures the centre
_I4 = np.eye(4)


class MotionModel:
    """Constant-velocity Kalman filter of one box centre, one step per frame.

    `accel_std` is the white-noise acceleration in px/frame^2 (eq. 6's sigma_a): on drone video it
    is mostly the camera's own motion, a share of the target's size per frame.
    """

    def __init__(
        self, center: tuple[float, float], speed_std: float, accel_std: float, max_std: float
    ) -> None:
        self.x = np.zeros(4)  # at rest: the first frame knows no velocity
        self.P: np.ndarray
        self.capped: bool
        self.restart(center, speed_std)
        self.accel_std = accel_std
        self.max_std = max_std  # positional std is capped here: a lost track's search stops growing
        self._Q = process_noise(1.0, accel_std)

    @property
    def center(self) -> tuple[float, float]:
        return (float(self.x[0]), float(self.x[1]))

    @property
    def velocity(self) -> tuple[float, float]:
        return (float(self.x[2]), float(self.x[3]))

    @property
    def position_std(self) -> tuple[float, float]:
        """Standard deviation of the centre along x and y, in pixels."""
        return (math.sqrt(self.P[0, 0]), math.sqrt(self.P[1, 1]))

    def predict(self) -> None:
        """Eq. 6: one frame ahead, X = A X, P = A P A^T + B Q B^T (positional std capped)."""
        self.x = _A @ self.x
        self.P = _A @ self.P @ _A.T + self._Q
        for i in (0, 1):
            if self.P[i, i] > self.max_std**2:  # scale row and column: P stays a covariance
                shrink = self.max_std / math.sqrt(self.P[i, i])
                self.P[i, :] *= shrink
                self.P[:, i] *= shrink
                self.capped = True

    def _innovation_variances(self, meas_std: float) -> tuple[float, float]:
        """The diagonal of the innovation covariance S = H P H^T + R.

        x and y never mix: A, Q and the first P are block-diagonal per axis (eq. 5-6), so
        P[0, 1] stays exactly 0 and S is diagonal. Its inverse and solves are then divisions,
        the very numbers LAPACK's solve returns for a diagonal S, at a fraction of the cost
        (the tracker asks for them several times per target and frame).
        """
        r = meas_std**2
        return (float(self.P[0, 0]) + r, float(self.P[1, 1]) + r)

    def mahalanobis2(self, center: tuple[float, float], meas_std: float) -> float:
        """Squared Mahalanobis distance nu^T S^-1 nu of a measured centre from the prediction
        (innovation nu = Z - H X, covariance S = H P H^T + R)."""
        sx, sy = self._innovation_variances(meas_std)
        nx, ny = center[0] - float(self.x[0]), center[1] - float(self.x[1])
        return nx * (nx / sx) + ny * (ny / sy)

    def restart(self, center: tuple[float, float], speed_std: float) -> None:
        """Start (again) at `center`, with the velocity coasted so far (0 on the first frame) and
        its std `speed_std`, as on the first frame.

        The coasted covariance is no guide: with the positional std capped (`max_std`) the
        position-velocity covariance no longer shrinks with the gap, so eq. 6's gain would read
        the whole jump to the re-detection (tens of pixels after a second) as one frame's
        velocity, and the next frame's single window would fall beside the target.
        """
        self.x = np.array([center[0], center[1], self.x[2], self.x[3]])
        self.P = np.diag([1.0, 1.0, speed_std**2, speed_std**2])
        self.capped = False  # the cap has cut the covariance since the last measurement

    def update(self, center: tuple[float, float], meas_std: float) -> None:
        """The Kalman measurement update with the correlation peak as Z = H X + V,
        V ~ N(0, meas_std^2 I): K = P H^T S^-1, X += K (Z - H X), P = (I - K H) P."""
        sx, sy = self._innovation_variances(meas_std)
        K = self.P[:, :2] @ np.array([[1.0 / sx, 0.0], [0.0, 1.0 / sy]])
        self.x = self.x + K @ (np.asarray(center) - self.x[:2])
        self.P = (_I4 - K @ _H) @ self.P
        self.capped = False
