"""The project's reference data, `../shared/data` beside the checkout: the benchmarks' default
inputs, and the one note a benchmark prints when they are absent (a user's clone has none), so
the part that needs them is skipped with a reason instead of failing."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

REFERENCE_DATA = Path("../shared/data")
SEQUENCES = (  # bench tracking's OTB/UAV123 folders
    REFERENCE_DATA / "tracking" / "uav123_10fps",
    REFERENCE_DATA / "tracking" / "drone_dev",
)
TSPLIB = REFERENCE_DATA / "tsplib"  # bench planning's .tsp files and optima.csv
MOT = REFERENCE_DATA / "tracking" / "mdmt_gt"  # bench prediction's MOT ground truth


def present(folders: Sequence[Path], part: str, option: str) -> list[Path]:
    """The folders that exist; when none does, one note says which `part` is skipped, what was
    looked for and which `option` gives the data."""
    found = [p for p in folders if p.is_dir()]
    if not found:
        where = ", ".join(str(p) for p in folders)
        print(f"note: {part} skipped: no {where} (pass {option})")
    return found
