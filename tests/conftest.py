"""Shared fixtures: where the reference data lives, and a skip when it is absent."""

from __future__ import annotations

from pathlib import Path

import pytest
from shared_data import shared_path


@pytest.fixture
def shared_data() -> Path:
    """`../shared/data` beside the checkout; skipped on a user's clone, which has none."""
    return shared_path()
