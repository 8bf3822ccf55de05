"""Where the next pass over a recorded source starts: one check for every source that seeks.

An MCAP recording and a video file both replay from a start time that `--start` or the console's
seek sets; a time that is not a number, before 0 or past the source's end is refused in the same
words for both. How a pass gets to its start (the MCAP index, the container's keyframes) is the
source's own.
"""

from __future__ import annotations

import math
from typing import ClassVar

from pipeline.errors import ConfigError


class SeekPoint:
    """`seek(seconds)` checks and keeps the start of the next pass; `start` reads it back."""

    duration_s: float  # the source's length (0: unknown, no end to check against)
    what: ClassVar[str]  # the source in the past-the-end message: "recording", "video"
    _start: float = 0.0

    @property
    def start(self) -> float:
        """Where the next pass starts, seconds after the source's first frame or message."""
        return self._start

    def seek(self, seconds: float) -> None:
        """Start the next pass at the first frame at or after `seconds`."""
        if not (math.isfinite(seconds) and seconds >= 0):
            raise ConfigError(f"seek time must be 0 or more seconds, got {seconds}")
        if self.duration_s and seconds > self.duration_s:
            raise ConfigError(
                f"seek to {seconds:g} s is past the end of the {self.what} "
                f"({self.duration_s:.2f} s)"
            )
        self._start = seconds
