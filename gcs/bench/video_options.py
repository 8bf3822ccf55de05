"""The `--video` options of `uavgcs bench replay` (light: the bench itself is `gcs.bench.video`)."""

from __future__ import annotations

import argparse


def add_video_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--video",
        action="store_true",
        help="H.264 1280x720: decode speed (ours, OpenCV, MCAP video), replay, live latency",
    )
    parser.add_argument(
        "--live-frames", type=int, default=300, help="frames of the live latency run (0: skip)"
    )
    parser.add_argument("--live-port", type=int, default=5610, help="loopback UDP port to use")
