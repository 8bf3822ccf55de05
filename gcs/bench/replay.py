"""`uavgcs bench replay`: replay speed of the whole engine, and memory on a large recording.

Speed: a synthetic recording (640x480 at 30 fps, 5 targets by default) is written with the
project's recorder, then replayed through the full mission loop (decode, KCF tracking, Kalman
prediction, ant-colony planning, the kinematic drone) as fast as possible; the figure is recording
seconds per wall second. Memory: a recording of `--big-mb` megabytes (the synthetic frames,
encoded once and repeated) is streamed through the frame source, decoding every frame, in a
child process whose peak resident memory is read from the kernel (getrusage of the child).
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2

from gcs.bench.report import print_table, write_json
from gcs.replay_run import run_replay
from pipeline.engine_config import EngineConfig
from replay.mcap_source import McapFrameSource
from replay.mcap_writer import MissionRecorder, record_frames
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene

# The child reports its own high-water mark (VmHWM belongs to the exec'd image; getrusage's
# maxrss would also count the pages the child shared with this process between fork and exec).
_STREAM = """
import sys, time
from pathlib import Path
from replay.mcap_source import McapFrameSource
t0 = time.perf_counter()
n = sum(1 for _ in McapFrameSource(sys.argv[1]))
elapsed = time.perf_counter() - t0
hwm = next(l for l in Path("/proc/self/status").read_text().splitlines() if l.startswith("VmHWM"))
print(n, elapsed, int(hwm.split()[1]))
"""


def run(args: argparse.Namespace) -> int:
    if args.video:
        from gcs.bench.video import run as run_video

        return run_video(args)
    spec = load_scenario(args.scenario).with_target_count(args.targets)
    spec = spec.replace(duration_s=args.frames / spec.fps)
    scene = SyntheticScene(spec, seed=args.seed)
    figures: dict = {"scenario": spec.name, "size": f"{spec.width}x{spec.height}", "fps": spec.fps}
    with tempfile.TemporaryDirectory(prefix="uavgcs-bench-") as tmp:
        path = Path(tmp) / "replay.mcap"
        record_frames(scene, path, {"scenario": spec.name, "seed": args.seed})
        figures.update(_speed(path, spec.drone_speed_m_s, args.workers))
        if args.big_mb > 0:
            figures.update(_memory(Path(tmp) / "big.mcap", scene, args.big_mb * 2**20))
    rows = [
        ["recording", f"{figures['size']} @ {spec.fps:g} fps, {spec.target_count} targets"],
        ["frames replayed", figures["frames"]],
        ["decode only, frames/s", figures["decode_fps"]],
        ["whole engine, frames/s", figures["replay_fps"]],
        ["whole engine, x real time (goal >= 5)", figures["x_real_time"]],
    ]
    if "stream_peak_rss_mb" in figures:
        rows += [
            ["streamed recording, MB", figures["stream_file_mb"]],
            ["streamed frames", figures["stream_frames"]],
            ["streamed frames/s (decode)", figures["stream_fps"]],
            ["peak resident memory, MB (goal < 500)", figures["stream_peak_rss_mb"]],
        ]
    print_table(
        "Replay of an MCAP recording (one process, 2-core machine)",
        ["", "value"],
        rows,
        explain={"value": "the figure the row names, in its unit (wall clock unless it says CPU)"},
    )
    write_json(args.json, figures)
    return 0


def _speed(path: Path, drone_speed: float, workers: int) -> dict:
    source = McapFrameSource(path)
    t0 = time.perf_counter()
    decoded = sum(1 for _ in source)
    decode_s = time.perf_counter() - t0
    config = EngineConfig(drone_speed=drone_speed, tracker_workers=workers)
    run_replay(McapFrameSource(path), config, max_frames=10)  # JIT-compiled kernels load here
    t0 = time.perf_counter()
    outcome = run_replay(McapFrameSource(path), config)
    elapsed = time.perf_counter() - t0
    frames = outcome.result.frames
    # recording time covered by the replayed frames, over the wall time it took
    covered = frames / source.frame_count * (source.duration_s + 1.0 / 30.0)
    return {
        "frames": frames,
        "decode_fps": decoded / decode_s,
        "replay_fps": frames / elapsed,
        "x_real_time": covered / elapsed,
        "replay_s": elapsed,
        "targets_visited": outcome.result.summary.targets_visited,
        "precision20": outcome.precision20,
    }


def _memory(path: Path, scene: SyntheticScene, size: int) -> dict:
    """Write `size` bytes of recording from the scene's frames, then stream it in a child."""
    # more distinct frames than fit in one chunk, so chunk compression finds no repeats
    frames = [scene.frame(i) for i in range(min(len(scene), 60))]
    encoded = [
        cv2.imencode(".jpg", f.image, [cv2.IMWRITE_JPEG_QUALITY, 80])[1].tobytes() for f in frames
    ]
    dt = 1.0 / scene.spec.fps
    with MissionRecorder(path, {"purpose": "bench replay memory"}) as rec:
        i = 0
        while i % 100 or path.stat().st_size < size:  # the file grows chunk by chunk
            k = i % len(frames)
            rec.write_frame(
                dataclasses.replace(frames[k], index=i, timestamp=i * dt), jpeg=encoded[k]
            )
            i += 1
    done = subprocess.run(
        [sys.executable, "-c", _STREAM, str(path)], capture_output=True, text=True, check=True
    )
    count, seconds, peak_kb = done.stdout.split()
    return {
        "stream_file_mb": path.stat().st_size / 2**20,
        "stream_frames": int(count),
        "stream_fps": int(count) / float(seconds),
        "stream_peak_rss_mb": int(peak_kb) / 1024,
    }
