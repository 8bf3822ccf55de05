"""What the mission engine reports: its state, each step's snapshot, events and the summary.

These are the engine's read model, shared by every face (console, replay and its MCAP recorder,
`uavgcs fly`, the experiments): immutable, so a snapshot can cross threads as it is.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.actions import RefusedAction
from pipeline.planner import Plan
from pipeline.stability import Stability
from pipeline.target_book import TargetState
from pipeline.types import Box, Command, Telemetry


class MissionState(enum.Enum):
    IDLE = "idle"  # watching and planning; the drone holds
    ACTIVE = "active"  # flying the tour
    HELD = "held"  # the operator paused the mission
    PAUSED = "paused"  # the link is lost; resumes by itself when it is back
    RETURNING = "returning"  # every target done: flying home
    LANDING = "landing"
    COMPLETE = "complete"


@dataclass(frozen=True)
class Event:
    """Something an operator should know, with when it happened."""

    time: float
    frame: int
    kind: str
    message: str
    data: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Replan:
    """One re-planning decision: why, the order before and after, and what it gained."""

    time: float
    frame: int
    reason: str
    old_order: tuple[int, ...]
    new_order: tuple[int, ...]
    gain_s: float | None  # mission time saved against keeping the old order; None if not comparable
    switched: bool
    home_time: float  # absolute time back home on the plan flown from now
    decision: str  # why the new order was taken or the old one kept (`ReplanPolicy.decide`)
    band_s: float = 0.0  # the gain's uncertainty as told, s (`Decision.band_s`)


@dataclass(frozen=True)
class TargetStatus:
    target_id: int
    state: TargetState
    box: Box
    confidence: float
    position: tuple[float, float]  # filtered ground position now, m
    velocity: tuple[float, float]
    position_cov: np.ndarray  # 2x2, m^2
    intercept_point: tuple[float, float] | None
    eta: float | None  # absolute time of the planned intercept
    order_index: int | None  # place in the tour, 0 = next
    visited_at: float | None

    @property
    def speed(self) -> float:
        return math.hypot(*self.velocity)


@dataclass(frozen=True)
class Snapshot:
    time: float
    frame_index: int
    mission: MissionState
    targets: tuple[TargetStatus, ...]
    plan: Plan | None
    command: Command
    telemetry: Telemetry
    replans: int
    last_replan: Replan | None
    visited: tuple[int, ...]
    events: tuple[Event, ...]  # raised during this step
    refused: tuple[RefusedAction, ...] = ()  # the step's operator actions that were not taken
    # order changes and flip-flops so far (the plan pane shows them)
    stability: Stability = field(default_factory=lambda: Stability(0, 0, 0.0))

    @property
    def order(self) -> tuple[int, ...]:
        return self.plan.order if self.plan else ()


@dataclass(frozen=True)
class MissionSummary:
    targets_total: int
    targets_visited: int
    visits: tuple[tuple[int, float], ...]  # (target id, mission time of the visit)
    not_visited: Mapping[int, str]  # target id -> why not
    mission_time_s: float | None  # start -> home again; None if it never got home
    returned_home: bool
    replans: int
    stability: Stability = field(default_factory=lambda: Stability(0, 0, 0.0))  # while planning

    @property
    def completed(self) -> bool:
        """Every target visited and home again; a mission without targets did nothing."""
        return (
            self.returned_home
            and self.targets_total > 0
            and self.targets_visited == self.targets_total
        )
