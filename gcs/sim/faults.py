"""Fault injection for the simulated vehicle: what the network and the vehicle do wrong, and when.

Times are wall-clock seconds since the vehicle was first armed (the network runs in real time even
when the vehicle's clock is sped up), so `--outage 5:8` is 3 s of silence for the ground station
starting 5 s into the flight, however long the ground station took to connect.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pipeline.errors import ConfigError


@dataclass(frozen=True)
class FaultPlan:
    """The faults of one run; the default injects none."""

    packet_loss: float = 0.0  # share of datagrams dropped, each direction, 0..1
    latency_s: float = 0.0  # added one-way delay
    outage: tuple[float, float] | None = None  # no datagram passes from t1 to t2
    outage_every: tuple[float, float] | None = None  # (period P, length D): silent D s every P s
    restart_at: float | None = None  # the autopilot reboots at this time
    restart_down_s: float = 2.0  # and is silent for this long while it boots
    low_battery: bool = False  # start with a battery near its critical level
    seed: int = 0  # for the packet-loss dice

    def __post_init__(self) -> None:
        if not 0.0 <= self.packet_loss < 1.0:
            raise ConfigError(f"packet loss must be 0..99 per cent, got {self.packet_loss:.0%}")
        if not (math.isfinite(self.latency_s) and 0.0 <= self.latency_s <= 5.0):
            raise ConfigError(f"latency must be 0..5000 ms, got {self.latency_s * 1000:g} ms")
        if self.outage is not None:
            t1, t2 = self.outage
            if not (math.isfinite(t1) and math.isfinite(t2) and 0.0 <= t1 < t2):
                raise ConfigError(f"an outage needs 0 <= T1 < T2, got {t1:g}:{t2:g}")
        if self.outage_every is not None:
            period, length = self.outage_every
            if not (math.isfinite(period) and math.isfinite(length) and 0 < length < period):
                raise ConfigError(f"periodic outages need 0 < D < P, got {period:g}:{length:g}")
        if self.restart_at is not None and not (
            math.isfinite(self.restart_at) and self.restart_at >= 0
        ):
            raise ConfigError(f"restart time must be >= 0 s, got {self.restart_at:g}")

    @property
    def network_faults(self) -> bool:
        outages = self.outage is not None or self.outage_every is not None
        return self.packet_loss > 0 or self.latency_s > 0 or outages

    def in_outage(self, t: float) -> bool:
        if self.outage is not None and self.outage[0] <= t < self.outage[1]:
            return True
        if self.outage_every is not None and t >= 0:
            period, length = self.outage_every
            return t % period >= period - length  # the last D s of every period
        return False

    def outage_between(self, a: float, b: float) -> bool:
        """Whether an outage covers any time from `a` to `b` (a <= b, the plan's clock)."""
        if self.outage is not None and a < self.outage[1] and b > self.outage[0]:
            return True
        if self.outage_every is not None and b >= 0:
            period, length = self.outage_every
            # periodic outages: [kP + P - D, kP + P) for k = 0, 1, ...
            for k in range(max(0, math.floor(a / period)), math.floor(b / period) + 1):
                if a < (k + 1) * period and b > (k + 1) * period - length:
                    return True
        return False


def parse_outage(text: str) -> tuple[float, float]:
    """'A:B' in seconds -> (a, b): an outage's T1:T2 or periodic outages' P:D."""
    try:
        a, b = text.split(":")
        return float(a), float(b)
    except ValueError:
        expected = "expected two times in seconds as A:B, e.g. 20:23"
        raise ConfigError(f"{expected}, got {text!r}") from None
