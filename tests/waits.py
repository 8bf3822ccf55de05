"""Tests wait on a condition with a timeout, never on a sleep: the one polling helper."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_until(predicate: Callable[[], bool], timeout: float, step: float = 0.05) -> bool:
    """Whether `predicate` held within `timeout` s (looked at every `step` s, and once at the end).
    The caller asserts on the answer, so a late event fails the test instead of passing it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()
