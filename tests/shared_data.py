"""The project's reference data (`../shared/data` beside the checkout): the one way a test reads it.

A user's clone has none, so a test that needs it is skipped, saying which path it looked for,
instead of failing. Use `shared_path` inside a test (or the `shared_data` fixture for the root)
and `shared_files` to parametrize over files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def _absent(path: Path) -> str:
    return f"reference data not found at {path} (a clone has no ../shared; the project's has)"


def shared_path(*parts: str) -> Path:
    """`../shared/data/PARTS...`, or the calling test is skipped with the path it looked for."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(_absent(path))
    return path


def shared_files(folder: str, pattern: str) -> list[Any]:
    """The files under `../shared/data/FOLDER` matching `pattern` (a glob), to parametrize a test
    with; when there are none, one parameter that skips with the path it looked for."""
    root = SHARED_DATA / folder
    files = sorted(root.glob(pattern)) if root.is_dir() else []
    skip = pytest.mark.skip(reason=_absent(root / pattern))
    return files or [pytest.param(None, id="absent", marks=skip)]
