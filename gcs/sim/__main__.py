"""`python -m gcs.sim ARGS` is `uavgcs sim-vehicle ARGS` without importing the whole CLI.

The full command line imports every subcommand (the tracker, filterpy, the console); the
simulator needs none of them, so tests and benchmarks start it this way in a fraction of the time.
"""

from __future__ import annotations

import argparse
import sys

from gcs.cli import sim_vehicle
from pipeline.errors import GcsError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gcs.sim")
    sim_vehicle.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["sim-vehicle", *(sys.argv[1:] if argv is None else argv)])
    try:
        return int(args.func(args))
    except GcsError as exc:
        print(f"sim-vehicle: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


raise SystemExit(main())
