"""Shared by the property-based (hypothesis) tests of the MCAP reader and the config loader.

CI runs a small number of examples per property, so the suite stays quick; the big run is the
same tests with more, asked for by an environment variable:

    UAVGCS_FUZZ_CASES=10000 python -m pytest tests/test_fuzz_mcap.py tests/test_fuzz_config.py

Each property counts the cases it ran and how they ended into `OUTCOMES`, printed at the end of
the run (`-s` shows it), so a report can give the counts.
"""

from __future__ import annotations

import os
import signal
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager

from hypothesis import HealthCheck, settings

CASES = int(os.environ.get("UAVGCS_FUZZ_CASES", "60"))

# no deadline: a slow example on a loaded machine is no failure; a hang is caught by the
# per-example alarm in the properties and by pytest-timeout
FUZZ = settings(
    max_examples=CASES,
    deadline=None,
    derandomize="UAVGCS_FUZZ_CASES" not in os.environ,  # CI: the same examples every run
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
)

OUTCOMES: Counter[str] = Counter()


class Hang(BaseException):
    """An example ran past its alarm (a BaseException, so no `except Exception` swallows it)."""


@contextmanager
def no_hang(seconds: float = 20.0) -> Iterator[None]:
    """Raise `Hang` in the body after `seconds` of wall clock (SIGALRM; main thread only)."""

    def ring(_signum: int, _frame: object) -> None:
        raise Hang(f"no result after {seconds} s")

    previous = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
