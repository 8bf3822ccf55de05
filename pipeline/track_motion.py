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


class MotionModel:
    """Constant-velocity Kalman filter of one box centre, one step per frame.

    `accel_std` is the white-noise acceleration in px/frame^2 (eq. 6's sigma_a): on drone video it
    is mostly the camera's own motion, a share of the target's size per frame.
    """

    def __init__(
        self, center: tuple[float, float], speed_std: float, accel_std: float, max_std: float
    ) -> None:
        self.x = np.array([center[0], center[1], 0.0, 0.0])
        self.P = np.diag([1.0, 1.0, speed_std**2, speed_std**2])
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

    def mahalanobis2(self, center: tuple[float, float], meas_std: float) -> float:
        """Squared Mahalanobis distance of a measured centre from the prediction (innovation
        covariance S = H P H^T + R)."""
        nu = np.asarray(center) - self.x[:2]
        S = self.P[:2, :2] + np.eye(2) * meas_std**2
        return float(nu @ np.linalg.solve(S, nu))

    def update(self, center: tuple[float, float], meas_std: float) -> None:
        """The Kalman measurement update with the correlation peak as Z = H X + V,
        V ~ N(0, meas_std^2 I): K = P H^T S^-1, X += K (Z - H X), P = (I - K H) P."""
        S = self.P[:2, :2] + np.eye(2) * meas_std**2
        K = self.P[:, :2] @ np.linalg.inv(S)
        self.x = self.x + K @ (np.asarray(center) - self.x[:2])
        self.P = (np.eye(4) - K @ _H) @ self.P
