"""TSPLIB readers: EUC_2D `.tsp` instances and an `optima.csv` of proven optimal lengths.

TSPLIB's EUC_2D distance is the Euclidean distance rounded to the nearest integer,
nint(sqrt(dx^2 + dy^2)); gaps are only comparable to the published optima with that metric.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.errors import SourceError


@dataclass(frozen=True)
class TspInstance:
    name: str
    coords: np.ndarray  # (n, 2)

    @property
    def n(self) -> int:
        return len(self.coords)

    def distance_matrix(self) -> np.ndarray:
        """TSPLIB EUC_2D distances: nint of the Euclidean distance, as float64."""
        diff = self.coords[:, None, :] - self.coords[None, :, :]
        return np.floor(np.sqrt((diff**2).sum(axis=2)) + 0.5)


def read_tsp(path: str | Path) -> TspInstance:
    """Read a TSPLIB file with EDGE_WEIGHT_TYPE EUC_2D and a NODE_COORD_SECTION."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SourceError(f"cannot read TSPLIB file {path}: {exc}") from exc
    header: dict[str, str] = {}
    coords: list[tuple[float, float]] = []
    in_coords = False
    for raw in lines:
        line = raw.strip()
        if not line or line == "EOF":
            if line == "EOF":
                break
            continue
        if in_coords:
            parts = line.split()
            if len(parts) < 3:
                break
            try:
                coords.append((float(parts[1]), float(parts[2])))
            except ValueError as exc:
                raise SourceError(f"{path}: bad coordinate line {line!r}") from exc
        elif line.startswith("NODE_COORD_SECTION"):
            in_coords = True
        elif ":" in line:
            key, value = line.split(":", 1)
            header[key.strip().upper()] = value.strip()
    kind = header.get("EDGE_WEIGHT_TYPE", "")
    if kind != "EUC_2D":
        raise SourceError(f"{path}: only EUC_2D instances are supported, this one is {kind or '?'}")
    dim = int(header.get("DIMENSION", len(coords)) or 0)
    if not coords or len(coords) != dim:
        raise SourceError(f"{path}: DIMENSION says {dim} nodes, the file lists {len(coords)}")
    arr = np.array(coords, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise SourceError(f"{path}: coordinates must be finite")
    return TspInstance(header.get("NAME", path.stem), arr)


def read_optima(path: str | Path) -> dict[str, float]:
    """`name,n,optimum` rows (a header line first) as {name: optimum}."""
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        return {row["name"].strip(): float(row["optimum"]) for row in rows}
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise SourceError(f"cannot read optima from {path}: {exc}") from exc
