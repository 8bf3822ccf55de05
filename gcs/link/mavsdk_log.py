"""MAVSDK's own log, routed: its debug chatter dropped, each warning or error said once.

MAVSDK writes every log line to stderr. A dead link makes it print "Sending message failed" for
every message it tries to send (thousands a minute at 20 Hz of setpoints), burying the one line
that matters. The ground station's process takes the log over once: debug and info lines are
dropped, and a warning or error reaches the subscribers (the vehicle link's events) the first
time it appears; repeats of it are only counted (`repeats`).
"""

from __future__ import annotations

import re
import threading
from collections.abc import Callable

from mavsdk.logging import LogLevel, log_subscribe

_lock = threading.Lock()
_seen: dict[str, int] = {}  # message (its numbers as #) -> times seen
_sinks: list[Callable[[str], None]] = []


def route_mavsdk_log(sink: Callable[[str], None]) -> Callable[[], None]:
    """Send MAVSDK's warnings and errors, once each, to `sink`; returns the unsubscribe."""
    with _lock:
        _sinks.append(sink)
    log_subscribe(_on_log)  # MAVSDK keeps one log callback: (re)take it

    def unsubscribe() -> None:
        with _lock:
            if sink in _sinks:
                _sinks.remove(sink)

    return unsubscribe


def repeats() -> dict[str, int]:
    """How many times each warning or error repeated after it was first said."""
    with _lock:
        return {text: n - 1 for text, n in _seen.items() if n > 1}


def _on_log(level: LogLevel, message: str, _file: str | None, _line: int) -> bool:
    """MAVSDK's callback (any of its threads); True keeps the line off stderr."""
    if level in (LogLevel.DEBUG, LogLevel.INFO):
        return True
    text = message.strip()
    key = re.sub(r"\d+", "#", text)  # "(25 so far)" and "(37 so far)" are the same message
    with _lock:
        count = _seen.get(key, 0) + 1
        _seen[key] = count
        sinks = list(_sinks) if count == 1 else []
    for sink in sinks:
        sink(f"MAVSDK {level.name.lower()}: {text}")
    return True
