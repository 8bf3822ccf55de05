"""Offboard setpoints from engine commands: what the link streams to the vehicle every tick.

PX4 flies an offboard position setpoint at its own maximum speed, so a GOTO with a speed limit is
flown as a velocity setpoint towards the point at that speed, and from its braking distance
(v_max^2 / (2 a)) on as a position setpoint, so the autopilot stops on the point from its own
state rather than from the link's telemetry, which is late. Altitude is a vertical
velocity from a proportional controller, limited to the climb rate. Everything is in the local
frame around home: east, north, up metres and m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pipeline.geodesy import bearing_deg
from pipeline.types import Command, CommandKind


@dataclass(frozen=True, slots=True)
class Setpoint:
    """One offboard setpoint: a position to hold or a velocity to fly, and the yaw to face."""

    position: tuple[float, float, float] | None = None  # east, north, up (m)
    velocity: tuple[float, float, float] | None = None  # east, north, up (m/s)
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class SetpointLimits:
    """How hard the link asks the vehicle to fly."""

    max_speed: float = 15.0  # m/s horizontal (the paper's drone; PX4 MPC_XY_VEL_MAX is 12)
    brake_accel: float = 3.0  # m/s^2 assumed for stopping (a GOTO's braking distance, a hold)
    arrive_radius: float = 0.3  # m: inside it, hold the point facing where the vehicle faces
    max_climb: float = 2.0  # m/s
    altitude_gain: float = 1.0  # 1/s: climb rate per metre of altitude error


def setpoint_for(
    cmd: Command,
    position: tuple[float, float],
    altitude: float,
    heading_deg: float,
    hold_at: tuple[float, float],
    mission_alt: float,
    limits: SetpointLimits,
) -> Setpoint:
    """The setpoint that carries out `cmd` from the vehicle's current position and altitude.

    `hold_at` is where a HOLD stops (the position when the hold began).
    LAND is the autopilot's job and never streamed, so it gets a hold too.
    """
    alt_sp = cmd.altitude if cmd.altitude is not None else mission_alt
    # Vertical P controller: climb = k (h_sp - h), clamped to the climb rate.
    climb = limits.altitude_gain * (alt_sp - altitude)
    climb = max(-limits.max_climb, min(limits.max_climb, climb))
    if cmd.kind is CommandKind.VELOCITY and cmd.velocity is not None:
        ve, vn = _capped(cmd.velocity, limits.max_speed)
        yaw = bearing_deg(ve, vn) if math.hypot(ve, vn) > 0.3 else heading_deg
        return Setpoint(velocity=(ve, vn, climb), yaw_deg=yaw)
    if cmd.kind is CommandKind.GOTO:
        goal = cmd.position
        if goal is None:
            raise ValueError("a GOTO command needs a position")
        de, dn = goal[0] - position[0], goal[1] - position[1]
        d = math.hypot(de, dn)
        vmax = min(limits.max_speed, cmd.speed or limits.max_speed)
        # Within the braking distance v_max^2 / (2 a) the point is a position setpoint: the
        # autopilot brakes onto it from where it truly is. A braking velocity v = sqrt(2 a d)
        # from telemetry that is late (a loaded ground station, a sped-up clock) overshoots by
        # v x latency, turns round out there and swings about the point.
        if d <= max(limits.arrive_radius, vmax**2 / (2.0 * limits.brake_accel)):
            yaw = heading_deg if d <= limits.arrive_radius else bearing_deg(de, dn)
            return Setpoint(position=(goal[0], goal[1], alt_sp), yaw_deg=yaw)
        return Setpoint(velocity=(de / d * vmax, dn / d * vmax, climb), yaw_deg=bearing_deg(de, dn))
    return Setpoint(position=(hold_at[0], hold_at[1], alt_sp), yaw_deg=heading_deg)


def _capped(v: tuple[float, float], vmax: float) -> tuple[float, float]:
    n = math.hypot(*v)
    if n <= vmax or n == 0:
        return (float(v[0]), float(v[1]))
    return (v[0] * vmax / n, v[1] * vmax / n)
