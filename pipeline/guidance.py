"""Guidance: from the plan's next target and the drone's telemetry to one vehicle `Command`.

A component of the engine with no state. Far from its target the drone flies to where the
forecast says they meet (a position setpoint, cut back to the ground the camera sees); within
`final_approach` it flies a velocity: flat out along the line of sight, or, when it knows the
target's velocity, that velocity plus the gap closed in `approach_time`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.motion import Motion
from pipeline.types import Command, CommandKind


@dataclass(frozen=True)
class GuidanceConfig:
    """The engine's settings of the same names (m, s, m/s)."""

    drone_speed: float = 15.0  # pursuit speed
    altitude: float = 30.0  # every setpoint's altitude above home
    final_approach: float = 30.0  # below this distance to the aim point, fly a velocity
    approach_time: float = 1.0  # T of the matched approach (0: always flat out at the aim)
    match_velocity: bool = True  # the drone knows the target's velocity (the predictive drone)
    pass_offset: float = 0.0  # the aim's shift off the target towards the next point, m


class Guidance:
    """The pursuit law: a goto towards the intercept, then a velocity on the final approach."""

    def __init__(self, config: GuidanceConfig | None = None) -> None:
        self.config = config or GuidanceConfig()

    def goto(self, point: tuple[float, float]) -> Command:
        """Fly to a fixed point at mission speed and altitude (home, say)."""
        speed, altitude = self.config.drone_speed, self.config.altitude
        return Command(CommandKind.GOTO, position=point, speed=speed, altitude=altitude)

    def pursue(
        self,
        now: float,
        drone: np.ndarray,
        motion: Motion,
        footprint: np.ndarray,
        then: np.ndarray | None = None,
    ) -> Command:
        """The command towards the target moving as `motion`, from the drone at `drone` (east,
        north, m) at time `now`, never aiming past the ground `footprint` (4 x 2) shows; `then`
        is where the tour goes after this target (the next intercept, or home)."""
        cfg = self.config
        # Aim where the forecast says the target will be met (where it is, if never).
        dt = motion.meet(now, drone, cfg.drone_speed)
        here = motion.at(now)
        aim = motion.at(now + dt) if math.isfinite(dt) else here
        # Never aim past the ground the camera sees: a target tracked inside it either turns
        # before the edge or leaves, and either way the edge is the last fix. The aim is cut
        # back to where the line here -> aim leaves the footprint: here + (aim - here) min(1, u).
        aim = here + (aim - here) * min(1.0, exit_time(here, aim - here, footprint))
        # A visit needs only the capture radius: aim (and close in) that much off the target
        # towards where the tour goes next, so the drone passes it on the near side instead of
        # flying through its middle and back out (`pass_offset`).
        shift = self._pass_shift(aim, then)
        aim, here = aim + shift, here + shift
        delta = aim - drone
        distance = float(np.hypot(*delta))
        point = (float(aim[0]), float(aim[1]))
        if distance > cfg.final_approach:
            return self.goto(point)
        # Final approach: full speed along the line of sight to the aim point, no braking ...
        direction = delta / distance if distance > 1e-9 else np.zeros(2)
        velocity = direction * cfg.drone_speed
        if cfg.match_velocity and cfg.approach_time > 0:
            # ... but once the drone can, it flies the target's velocity plus the gap r closed in
            # approach_time T, v = v_target + r / T (r shrinks as e^(-t / T)): slower than flat
            # out, so at the acceleration limit it turns tighter and sweeps past fewer targets it
            # passes close by, and it meets each one near its velocity, not across it.
            match = motion.velocity_at(now) + (here - drone) / cfg.approach_time
            if float(np.hypot(*match)) <= cfg.drone_speed:
                velocity = match
        return Command(
            CommandKind.VELOCITY,
            position=point,
            velocity=(float(velocity[0]), float(velocity[1])),
            speed=cfg.drone_speed,
            altitude=cfg.altitude,
        )

    def _pass_shift(self, aim: np.ndarray, then: np.ndarray | None) -> np.ndarray:
        """The aim's shift towards `then`: `pass_offset` metres, or all the way if nearer."""
        offset = self.config.pass_offset
        if then is None or offset <= 0.0:
            return np.zeros(2)
        towards = np.asarray(then, dtype=np.float64) - aim
        d = float(np.hypot(*towards))
        return towards * (min(offset, d) / d) if d > 1e-9 else np.zeros(2)


def pass_offset(capture_radius: float, share: float, speed: float, accel: float) -> float:
    """How far off each target the drone aims, towards the tour's next point (m): `share` of the
    capture radius r, as far as the drone can turn onto it. Its turns have radius s^2 / a; a drone
    that turns within r (a walker's pursuer at 3 m/s: 1.5 m) can pick the side of the capture
    circle it passes, while one that sweeps wide (15 m/s at 6 m/s^2: 37 m) would only trade the
    visit's margin for a miss, so the offset shrinks by r a / s^2 once that is under 1."""
    turn = speed * speed / accel
    return share * capture_radius * min(1.0, capture_radius / turn) if turn > 0 else 0.0


def exit_time(p: np.ndarray, v: np.ndarray, polygon: np.ndarray) -> float:
    """When the ray p + v t, from p inside the convex polygon, leaves it (inf if it never does).

    Per edge a -> b the ray meets the edge's line where cross(b - a, p + v t - a) = 0; from inside,
    the first such crossing at t > 0 is the exit.
    """
    exits = []
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        e = b - a
        side = e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])
        rate = e[0] * v[1] - e[1] * v[0]
        if rate != 0.0 and (t := -side / rate) > 0.0:
            exits.append(t)
    return min(exits) if exits else math.inf
