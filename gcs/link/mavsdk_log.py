"""MAVSDK's own log, routed through the project's logging: quiet by default, each warning or
error said once.

MAVSDK writes every log line to stderr, coloured with terminal escape codes whether or not
stderr is a terminal. A dead link makes it print "Sending message failed" for every message it
tries to send (thousands a minute at 20 Hz of setpoints), burying the one line that matters. The
process takes the log over once: every line, escape codes stripped, goes to the `uavgcs.mavsdk`
logger at its level (nothing handles it unless `uavgcs --debug` asks, `gcs.cli.show_debug_log`),
and a warning or error reaches the subscribers (the vehicle link's events) the first time it
appears; repeats of it are only counted (`repeats`).
"""

from __future__ import annotations

import logging
import re
import threading
from collections.abc import Callable

from mavsdk.logging import LogLevel, log_subscribe

LOG = logging.getLogger("uavgcs.mavsdk")
logging.getLogger("uavgcs").addHandler(logging.NullHandler())  # quiet unless --debug adds one
_LEVELS = {
    LogLevel.DEBUG: logging.DEBUG,
    LogLevel.INFO: logging.INFO,
    LogLevel.WARN: logging.WARNING,
    LogLevel.ERROR: logging.ERROR,
}
_ESCAPES = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")  # colour codes, should a message carry any
_lock = threading.Lock()
_seen: dict[str, int] = {}  # message (its numbers as #) -> times seen
_sinks: list[Callable[[str], None]] = []


def route_mavsdk_log(sink: Callable[[str], None]) -> Callable[[], None]:
    """Send MAVSDK's warnings and errors, once each, to `sink`; returns the unsubscribe."""
    with _lock:
        _sinks.append(sink)
    take_mavsdk_log()

    def unsubscribe() -> None:
        with _lock:
            if sink in _sinks:
                _sinks.remove(sink)

    return unsubscribe


def take_mavsdk_log() -> None:
    """MAVSDK's lines to the `uavgcs.mavsdk` logger from now on, none to stderr as they are.

    Call it before the first `Mavsdk` is made: that prints MAVSDK's version line."""
    log_subscribe(_on_log)  # MAVSDK keeps one log callback: (re)take it


def repeats() -> dict[str, int]:
    """How many times each warning or error repeated after it was first said."""
    with _lock:
        return {text: n - 1 for text, n in _seen.items() if n > 1}


def _on_log(level: LogLevel, message: str, _file: str | None, _line: int) -> bool:
    """MAVSDK's callback (any of its threads); True keeps the line off stderr."""
    text = _ESCAPES.sub("", message).strip()
    LOG.log(_LEVELS.get(level, logging.WARNING), "%s", text)
    if level in (LogLevel.DEBUG, LogLevel.INFO):
        return True
    key = re.sub(r"\d+", "#", text)  # "(25 so far)" and "(37 so far)" are the same message
    with _lock:
        count = _seen.get(key, 0) + 1
        _seen[key] = count
        sinks = list(_sinks) if count == 1 else []
    for sink in sinks:
        sink(f"MAVSDK {level.name.lower()}: {text}")
    return True
