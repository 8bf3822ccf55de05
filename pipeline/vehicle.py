"""The vehicle interface the engine flies, and the in-process kinematic drone.

Two implementations obey the same `Command`s and report the same `Telemetry`: `KinematicVehicle`
here (fast, deterministic, for headless runs and tests) and the MAVSDK vehicle in `gcs/`, which
flies PX4 SITL, a real drone or the project's simulated MAVLink vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pipeline.geodesy import bearing_deg
from pipeline.types import Command, CommandKind, Telemetry


def stopping_point(
    position: tuple[float, float], velocity: tuple[float, float], accel: float
) -> tuple[float, float]:
    """Where braking at `accel` stops: p + v |v| / (2 a), the hold point of a moving vehicle."""
    k = math.hypot(*velocity) / (2.0 * accel)
    return (position[0] + velocity[0] * k, position[1] + velocity[1] * k)


class Vehicle(Protocol):
    """What a mission needs of a vehicle. Times are seconds on the mission's clock."""

    def start(self, altitude: float) -> None:
        """Arm and take off to `altitude`; return when it is ready to take commands."""

    def command(self, cmd: Command) -> None:
        """Replace the current command; it holds until the next one."""

    def advance(self, t: float) -> Telemetry:
        """Let the vehicle run until mission time `t` and return its telemetry then."""

    def close(self) -> None:
        """Stop streaming and release the link; safe to call twice."""


@dataclass
class KinematicLimits:
    """A multicopter reduced to a point: speed and acceleration bounds in the horizontal plane."""

    max_speed: float = 15.0  # m/s, the paper's drone at 2 px/frame, 0.25 m/px, 30 fps
    max_accel: float = 6.0  # m/s^2
    climb_rate: float = 3.0  # m/s


class KinematicVehicle:
    """Point-mass drone with bounded speed and acceleration, integrated at a fixed sub-step.

    A GOTO accelerates towards the point and brakes so it stops there (v = sqrt(2 a d)); a VELOCITY
    command tracks the given velocity within the same limits. Deterministic: same commands and
    times give the same path.
    """

    def __init__(
        self,
        limits: KinematicLimits | None = None,
        position: tuple[float, float] = (0.0, 0.0),
        dt: float = 0.01,
    ) -> None:
        self.limits = limits or KinematicLimits()
        self._pos = np.array(position, dtype=np.float64)
        self._vel = np.zeros(2)
        self._alt = 0.0
        self._target_alt = 0.0
        self._t: float | None = None
        self._dt = dt
        self._cmd = Command(CommandKind.HOLD)
        self._armed = False
        self.distance_flown = 0.0

    def start(self, altitude: float) -> None:
        self._armed = True
        self._target_alt = altitude
        self._alt = altitude  # the mission clock starts at altitude: take-off is not timed

    def command(self, cmd: Command) -> None:
        self._cmd = cmd

    def advance(self, t: float) -> Telemetry:
        if self._t is None:
            self._t = t
        while self._t < t - 1e-12:
            h = min(self._dt, t - self._t)
            self._step(h)
            self._t += h
        return self._telemetry()

    def close(self) -> None:
        self._cmd = Command(CommandKind.HOLD)

    def _desired_velocity(self) -> np.ndarray:
        cmd, lim = self._cmd, self.limits
        if cmd.kind is CommandKind.VELOCITY and cmd.velocity is not None:
            v = np.asarray(cmd.velocity, dtype=np.float64)
            n = float(np.hypot(*v))
            return v * (lim.max_speed / n) if n > lim.max_speed else v
        if cmd.kind is CommandKind.GOTO:  # LAND and HOLD stop in place
            goal = np.asarray(cmd.position)
            delta = goal - self._pos
            d = float(np.hypot(*delta))
            if d < 1e-9:
                return np.zeros(2)
            vmax = min(lim.max_speed, cmd.speed or lim.max_speed)
            # Brake in time to stop at the goal: v = sqrt(2 a d).
            speed = min(vmax, math.sqrt(2.0 * lim.max_accel * d))
            return delta * (speed / d)
        return np.zeros(2)

    def _step(self, h: float) -> None:
        dv = self._desired_velocity() - self._vel
        n = float(np.hypot(*dv))
        amax = self.limits.max_accel * h
        if n > amax:
            dv *= amax / n
        new_vel = self._vel + dv
        step = 0.5 * (self._vel + new_vel) * h
        self._pos += step
        self._vel = new_vel
        self.distance_flown += float(np.hypot(*step))
        if self._cmd.kind is CommandKind.LAND:
            self._alt = max(0.0, self._alt - self.limits.climb_rate * h)
        elif self._cmd.altitude is not None:
            self._target_alt = self._cmd.altitude
        if self._cmd.kind is not CommandKind.LAND and self._alt != self._target_alt:
            climb = self.limits.climb_rate * h
            self._alt += max(-climb, min(climb, self._target_alt - self._alt))

    def _telemetry(self) -> Telemetry:
        vx, vy = self._vel
        in_air = self._alt > 0.05
        return Telemetry(
            time=self._t or 0.0,
            position=(float(self._pos[0]), float(self._pos[1])),
            velocity=(float(vx), float(vy)),
            altitude=self._alt,
            heading_deg=bearing_deg(vx, vy) if (vx or vy) else 0.0,
            flight_mode=self._cmd.kind.value.upper(),
            armed=self._armed,
            in_air=in_air,
        )
