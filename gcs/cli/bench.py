"""`uavgcs bench KIND`: measured speed and quality, side by side with peer tools."""

from __future__ import annotations

import argparse
import importlib

BENCHES = (
    "gcs.bench.synth",
    "gcs.bench.prediction",
    "gcs.bench.planning",
    "gcs.bench.tracking",
    "gcs.bench.replay",
    "gcs.bench.vehicle",
    "gcs.bench.pipeline",
    "gcs.console.bench",
)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("bench", help="run a benchmark and print a table (--json to save it)")
    kinds = parser.add_subparsers(dest="bench", metavar="KIND", title="benchmarks", required=True)
    for name in BENCHES:
        importlib.import_module(name).register(kinds)
