"""Who flies the vehicle: the link's control mode, the operator's override, and their changes.

The link flies the engine's commands as offboard setpoints, or as goto_location where offboard is
refused; the autopilot flies its own RTL or LAND; before the first take-off, and after an
autopilot restart, nobody does (idle). On top, an operator's action (hold, return, land, abort)
overrides the engine until it is lifted. Both are written from the caller's thread (operator
actions, the engine's LAND) and the link's loop thread (offboard entry, recovery, failsafes), so
every change is one method here that holds the link's lock and checks the transition.
"""

from __future__ import annotations

import enum
import threading


class ControlMode(enum.Enum):
    IDLE = "idle"  # not flown by the link: before take-off, or after an autopilot restart
    OFFBOARD = "offboard"  # setpoints streamed at setpoint_hz
    GOTO = "goto"  # offboard refused: DO_REPOSITION towards the commands' points
    AUTOPILOT = "autopilot"  # the autopilot's own RTL or LAND (ours, the operator's, a failsafe)


class Override(enum.Enum):
    """An operator action in force over the engine's commands."""

    HOLD = "hold"  # hover where the vehicle stopped, until resumed
    RETURN = "return"  # the autopilot's RTL
    LAND = "land"  # land where it is
    ABORT = "abort"  # land where it is; nothing but closing the link after


_M = ControlMode
# Which mode may follow which (a mode may always be entered again). GOTO never goes back to
# OFFBOARD by itself: only a take-back from the autopilot or a restart tries offboard again.
TRANSITIONS: dict[ControlMode, frozenset[ControlMode]] = {
    _M.IDLE: frozenset({_M.OFFBOARD, _M.GOTO, _M.AUTOPILOT}),
    _M.OFFBOARD: frozenset({_M.GOTO, _M.AUTOPILOT, _M.IDLE}),
    _M.GOTO: frozenset({_M.AUTOPILOT, _M.IDLE}),
    _M.AUTOPILOT: frozenset({_M.OFFBOARD, _M.GOTO, _M.IDLE}),
}


class Control:
    """The control mode, the override and whether we are flying, under the link's lock."""

    def __init__(self, lock: threading.RLock) -> None:
        self._lock = lock
        self._mode = ControlMode.IDLE
        self._override: Override | None = None
        self._flying = False  # we took off and have not landed on purpose
        # Bumped at every hand-over to the autopilot: a take-back started before one (a recovery
        # re-entering offboard) must not take the vehicle back from a landing ordered since.
        self.handovers = 0

    @property
    def mode(self) -> ControlMode:
        with self._lock:
            return self._mode

    @property
    def override(self) -> Override | None:
        with self._lock:
            return self._override

    @property
    def flying(self) -> bool:
        with self._lock:
            return self._flying

    def enter(self, mode: ControlMode) -> None:
        """Fly in `mode` from now; a RuntimeError (a bug in the link) for a transition that
        `TRANSITIONS` does not allow."""
        with self._lock:
            if mode is not self._mode and mode not in TRANSITIONS[self._mode]:
                move = f"{self._mode.value} to {mode.value}"
                raise RuntimeError(f"link control cannot go from {move}")
            self._mode = mode

    def enter_unless_handed_over(self, mode: ControlMode, since: int) -> bool:
        """Fly in `mode` unless the autopilot was handed the vehicle after `handovers` was
        `since` (False then, and nothing changes): atomic, so a LAND cannot slip in between."""
        with self._lock:
            if self.handovers != since:
                return False
            self.enter(mode)
            return True

    def took_off(self) -> None:
        """Airborne on our take-off: a later loss of control is to be recovered from."""
        with self._lock:
            self._flying = True

    def to_autopilot(self, override: Override | None = None) -> None:
        """The autopilot flies (RTL or LAND) and landing is wanted, not a restart to recover
        from; with the operator's `override`, if it is theirs."""
        with self._lock:
            self.enter(ControlMode.AUTOPILOT)
            self.handovers += 1
            self._flying = False
            if override is not None:
                self._override = override

    def landed_by_restart(self) -> None:
        """The autopilot restarted and we do not take off again: nothing to recover."""
        with self._lock:
            self._flying = False

    def set_override(self, override: Override | None) -> None:
        with self._lock:
            self._override = override
