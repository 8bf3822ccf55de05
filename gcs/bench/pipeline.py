"""`uavgcs bench pipeline`: frames per second of the whole headless loop, tracker included.

The same mission is run four ways, side by side: the full loop (scene rendering, KCF tracking,
prediction, planning, the kinematic drone), the full loop streaming to a Foxglove live view that
no client watches (what `--foxglove` costs a mission nobody looks at: nothing, by design), the
loop observing ground truth instead of tracking (what planning and prediction cost), and the
scene renderer alone (the source's own cost).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

from gcs.bench.report import print_table, write_json
from gcs.cli.synth import scene_from_args
from gcs.experiments import fly, paper_config
from gcs.live_view import LiveView
from pipeline.engine import Snapshot
from pipeline.engine_config import EngineConfig
from pipeline.types import Frame
from replay.mcap_steps import live_steps
from replay.synthetic import SyntheticScene


def _timed(label: str, scene: SyntheticScene, run: Callable[[SyntheticScene], int]) -> list:
    t0, c0 = time.perf_counter(), time.process_time()
    frames = run(scene)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    fps = frames / wall if wall > 0 else float("inf")
    return [label, frames, fps, fps / scene.spec.fps, 1e3 * cpu / max(frames, 1)]


def _render_only(scene: SyntheticScene) -> int:
    for i in range(len(scene)):
        scene.frame(i)
    return len(scene)


def run(args: argparse.Namespace) -> int:
    spec = scene_from_args(args).spec
    config = paper_config(spec, EngineConfig(land_at_home=False))

    def fresh() -> SyntheticScene:
        scene = SyntheticScene(spec, args.seed)
        scene.frame(0)  # the terrain is rendered once, before the clock starts
        return scene

    fly(SyntheticScene(spec.replace(duration_s=1.0), args.seed), config)  # compile numba kernels
    # CPU seconds of the loop's thread inside the live view's step recording (thread time: the
    # wall clock would also count the other threads and processes it waited for)
    spent = [0.0]
    with LiveView("127.0.0.1", 0) as live:  # a free port; nobody connects
        steps = live_steps(live)
        assert steps is not None

        def record(frame: Frame, snap: Snapshot) -> None:
            t0 = time.thread_time()
            steps.record(frame, snap)
            spent[0] += time.thread_time() - t0

        watched = _timed(
            "engine + KCF tracker, live view without a client",
            fresh(),
            lambda s: fly(s, config, on_step=record).frames,
        )
    live_us = 1e6 * spent[0] / max(watched[1], 1)
    rows = [
        _timed("engine + KCF tracker", fresh(), lambda s: fly(s, config).frames),
        watched,
        _timed("engine on ground truth", fresh(), lambda s: fly(s, config, truth=True).frames),
        _timed("scene rendering only", fresh(), _render_only),
    ]
    print_table(
        f"Headless pipeline: {spec.name} {spec.width}x{spec.height} @ {spec.fps:g} fps, "
        f"{spec.target_count} targets, up to {len(fresh())} frames",
        ["loop", "frames", "frames/s", "x real time", "CPU ms/frame"],
        rows,
        explain={
            "loop": "the whole engine with the KCF tracker (and with a live view no client "
            "watches), on ground truth (no tracker), or only rendering the scene",
            "frames": "frames the loop ran until the mission ended",
            "frames/s / x real time": "wall-clock speed; x real time is frames/s over the "
            "scene's fps (above 1: faster than the camera)",
            "CPU ms/frame": "process CPU time a frame, less sensitive to other load",
        },
    )
    print(f"live view without a client: {live_us:.1f} us CPU per frame spent recording the step")
    keys = ("full", "full_live_view", "truth", "render")
    write_json(args.json, {
        "scenario": spec.name,
        "targets": spec.target_count,
        "live_view_us_per_frame": live_us,
        **{k: {"frames": r[1], "frames_per_s": r[2], "realtime_factor": r[3],
               "cpu_ms_per_frame": r[4]} for k, r in zip(keys, rows, strict=True)},
    })  # fmt: skip
    return 0
