"""`uavgcs bench synth`: how fast the synthetic scene renders frames."""

from __future__ import annotations

import argparse
import time

from gcs.bench.report import print_table, write_json
from gcs.cli.synth import scene_from_args


def run(args: argparse.Namespace) -> int:
    scene = scene_from_args(args)
    t0 = time.perf_counter()
    scene.frame(0)  # terrain and noise bank are rendered once, on first use
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(len(scene)):
        scene.frame(i)
    elapsed = time.perf_counter() - t0
    spec = scene.spec
    fps = len(scene) / elapsed
    row = [spec.name, f"{spec.width}x{spec.height}", spec.target_count, len(scene), setup, fps]
    print_table(
        "Synthetic scene generation (one core)",
        ["scenario", "size", "targets", "frames", "setup s", "frames/s"],
        [row],
        explain={
            "scenario / size / targets / frames": "the scene generated (data/scenarios.toml)",
            "setup s": "rendering the terrain and noise bank, once, before the first frame",
            "frames/s": "frames rendered a second after that, one core",
        },
    )
    write_json(
        args.json,
        {"scenario": spec.name, "targets": spec.target_count, "frames": len(scene),
         "setup_s": setup, "frames_per_s": fps},
    )  # fmt: skip
    return 0
