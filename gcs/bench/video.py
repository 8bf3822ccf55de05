"""`uavgcs bench replay --video`: H.264 decoding, a replay of real-size video, live latency.

A synthetic scene at 1280x720, 30 fps with 5 targets is encoded once as an H.264 MP4 file and as
an MCAP recording of `foxglove.CompressedVideo`. Then, side by side:

- decode only, frames/s to BGR pixels: the MP4 through our `VideoFrameSource` (PyAV), the same
  MP4 through OpenCV's `VideoCapture` (the peer), and the MCAP through `McapFrameSource`;
- the whole engine over the MP4 (decode, KCF tracking of the 5 targets marked on the first frame,
  prediction, planning, the kinematic drone) as fast as it goes, every frame, as a multiple of
  real time: the file's time its frames cover (container timestamps) over the wall time. The
  tracker runs on the threads replay gives it (`--workers`, 0: `tracker_threads`); on more than
  one, the replay is run again on one thread, and the two must agree on every track, the drone's
  path and the mission;
- the same with `--out`, the JPEG recording `replay --out` writes (on the writer's thread,
  `replay.step_writer`);
- live latency: a PyAV sender streams the same scene at 640x480 (a smaller picture than the
  files, as the sender's own encoder shares the machine), 30 fps MPEG-TS over loopback UDP, each
  frame numbered in its pixels, and the time from its send to the engine step that gets it is
  measured per frame, with the scene's 5 targets tracked all along.

The decode and replay figures are each the median of `--rounds` runs (3), the decoders taking
turns (ours, the peer, MCAP, ours...): one run of a second or two swings by 20 % with the load of
a shared 2-core machine, and alternating puts any change of load on both sides alike. The JSON
has every run.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from gcs.bench.report import print_table, write_json
from gcs.replay_run import ReplayOutcome, run_replay
from pipeline.camera import FixedScale
from pipeline.engine import AddTarget, MissionEngine
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from pipeline.mission import step_mission
from pipeline.observe import tracker_threads
from pipeline.types import Box
from pipeline.vehicle import KinematicVehicle
from replay.mcap_source import McapFrameSource
from replay.mcap_writer import record_frames
from replay.scenario import ScenarioSpec, load_scenario
from replay.synthetic import SyntheticScene
from replay.video_encode import write_video_file
from replay.video_send import Sender, back_and_forth, read_stamp
from replay.video_source import VideoFrameSource
from replay.video_stream import LiveVideoSource


def _decode_rate(frames_of: Callable[[], Iterable[object]]) -> tuple[int, float, float]:
    """(frames, frames/s, CPU ms per frame over every thread: what a loaded machine blurs less)."""
    t0, c0 = time.perf_counter(), time.process_time()
    n = sum(1 for _ in frames_of())
    return n, n / (time.perf_counter() - t0), 1e3 * (time.process_time() - c0) / max(n, 1)


def _decode_rates(
    decoders: dict[str, Callable[[], Iterable[object]]], rounds: int
) -> tuple[int, dict[str, Any]]:
    """Each decoder `rounds` times, in turn (ours, the peer, ours...), so a change in the load
    falls on both alike; the figures are each one's median run, and every run's frames/s too."""
    runs: dict[str, list[tuple[float, float]]] = {name: [] for name in decoders}
    n = 0
    for _ in range(rounds):
        for name, frames_of in decoders.items():
            n, rate, cpu = _decode_rate(frames_of)
            runs[name].append((rate, cpu))
    figures: dict[str, Any] = {}
    for name, measured in runs.items():
        fps = [f for f, _ in measured]
        figures[f"decode_fps_{name}"] = statistics.median(fps)
        figures[f"decode_cpu_ms_{name}"] = statistics.median(c for _, c in measured)
        figures[f"decode_fps_{name}_runs"] = fps
    return n, figures


def _opencv_frames(path: Path) -> Iterator[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    try:
        while True:
            ok, image = cap.read()
            if not ok:
                return
            yield image
    finally:
        cap.release()


def _latency(frames: int, port: int, spec: ScenarioSpec, seed: int) -> dict:
    """Send-to-engine latency of a 30 fps 640x480 MPEG-TS stream over loopback, per frame: from
    the sender muxing the frame to the engine step that gets it, the scene's targets tracked
    throughout (marked on the first frame received with that picture's ground-truth boxes; the
    mission is not started, so it never ends early)."""
    seconds = min(5.0, frames / spec.fps + 1.0)  # sent forward then backward as long as it takes
    small = spec.replace(width=640, height=480, home_px=(320.0, 440.0), duration_s=seconds)
    scene = SyntheticScene(small, seed=seed)
    pictures = [scene.frame(i) for i in range(len(scene))]
    sender = Sender(port, images=[p.image for p in pictures]).start()
    source = LiveVideoSource(f"udp://127.0.0.1:{port}", georeference=FixedScale(0.25))
    engine = MissionEngine(EngineConfig())  # its tracker on the threads replay gives it
    vehicle = KinematicVehicle()
    vehicle.start(engine.config.altitude)
    delays: list[float] = []
    try:
        for k, frame in enumerate(itertools.islice(source, frames)):
            number = read_stamp(frame.image)
            sent = sender.sent.get(number)
            if sent is not None:
                delays.append(time.monotonic() - sent)
            marks: list[AddTarget] = []
            if k == 0:
                shown = pictures[back_and_forth(len(pictures), number)]
                marks = [AddTarget(t.box) for t in shown.truth or () if t.in_frame]
            step_mission(frame, engine, vehicle, marks)
    finally:
        source.close()
        sender.stop()
    delays.sort()
    p95 = delays[round(0.95 * (len(delays) - 1))] if delays else None
    return {
        "live_frames": len(delays),
        "live_latency_median_ms": 1e3 * statistics.median(delays) if delays else None,
        "live_latency_p95_ms": 1e3 * p95 if p95 is not None else None,
        "live_latency_max_ms": 1e3 * delays[-1] if delays else None,
        "live_dropped": source.report.dropped,
    }


def _timed_replay(
    mp4: Path, geo: FixedScale, config: EngineConfig, targets: list[Box], out: Path | None = None
) -> tuple[ReplayOutcome, dict[str, float]]:
    """The whole engine over the MP4 (recorded to `out` as `replay --out` does), and how fast:
    x real time from the container's frame times."""
    source = VideoFrameSource(mp4, georeference=geo)
    t0, c0, m0 = time.perf_counter(), time.process_time(), time.thread_time()
    outcome = run_replay(source, config, targets=targets, out=out)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    engine_cpu = time.thread_time() - m0  # this thread runs the engine; decoding is ahead
    frames, path = outcome.result.frames, outcome.result.path  # a (t, east, north) per frame
    # the file's time they cover: the first to the last frame's container time, plus its own
    covered = path[-1][0] - path[0][0] + 1.0 / source.fps
    return outcome, {
        "replay_frames": frames,
        "replay_fps": frames / elapsed,
        "replay_cpu_ms": 1e3 * cpu / max(frames, 1),
        "replay_engine_cpu_ms": 1e3 * engine_cpu / max(frames, 1),
        "replay_x_real_time": covered / elapsed,
    }


def _median_replay(rounds: int, *args: Any) -> tuple[ReplayOutcome, dict[str, Any]]:
    """`_timed_replay` `rounds` times: the figures of the run with the median speed (one run's
    figures, so they agree with each other), and every run's x real time."""
    runs = [_timed_replay(*args) for _ in range(rounds)]
    runs.sort(key=lambda run: run[1]["replay_x_real_time"])
    outcome, timing = runs[len(runs) // 2]
    return outcome, {
        **timing,
        "replay_x_real_time_runs": [t["replay_x_real_time"] for _, t in runs],
    }


def _result(outcome: ReplayOutcome) -> tuple:
    """What a replay decided: every target's track, the drone's path and the mission summary."""
    return outcome.target_tracks, outcome.result.path, outcome.result.as_dict()


def run(args: argparse.Namespace) -> int:
    if args.rounds < 1:
        raise ConfigError(f"--rounds must be at least 1, got {args.rounds}")
    spec = load_scenario(args.scenario).with_target_count(args.targets)
    spec = spec.replace(
        width=1280, height=720, home_px=(640.0, 660.0), duration_s=args.frames / spec.fps
    )
    scene = SyntheticScene(spec, seed=args.seed)
    figures: dict = {"size": "1280x720", "fps": spec.fps, "targets": spec.target_count}
    with tempfile.TemporaryDirectory(prefix="uavgcs-bench-video-") as tmp:
        mp4, mcap = Path(tmp) / "scene.mp4", Path(tmp) / "scene.mcap"
        write_video_file(mp4, scene, spec.fps)
        record_frames(scene, mcap, {"scenario": spec.name, "seed": args.seed}, video="h264")
        geo = FixedScale(spec.metres_per_pixel)
        n, decoding = _decode_rates(
            {
                "pyav": lambda: VideoFrameSource(mp4, georeference=geo),
                "opencv": lambda: _opencv_frames(mp4),
                "mcap": lambda: McapFrameSource(mcap),
            },
            args.rounds,
        )
        figures.update(decoding, frames=n, rounds=args.rounds)
        figures.update(mp4_mb=mp4.stat().st_size / 2**20, mcap_mb=mcap.stat().st_size / 2**20)
        targets = [t.box for t in scene.frame(0).truth or () if t.in_frame]
        workers = tracker_threads(args.workers)
        config = EngineConfig(drone_speed=spec.drone_speed_m_s, tracker_workers=workers)
        warm = VideoFrameSource(mp4, georeference=geo)
        run_replay(warm, config, targets=targets, max_frames=10)  # JIT-compiled kernels load here
        outcome, timing = _median_replay(args.rounds, mp4, geo, config, targets)
        figures.update(tracker_workers=workers, **timing)
        figures.update(targets_visited=outcome.result.summary.targets_visited)
        if workers != 1:  # the same replay on one tracker thread: its speed, and the same result
            alone, timing = _timed_replay(mp4, geo, config.replace(tracker_workers=1), targets)
            figures.update({f"{k}_1_thread": v for k, v in timing.items()})
            figures["same_result_1_thread"] = _result(alone) == _result(outcome)
        # `replay --out`: the JPEG recording is built and encoded on the writer's thread
        _, timing = _median_replay(args.rounds, mp4, geo, config, targets, Path(tmp) / "run.mcap")
        figures.update({f"{k}_out": v for k, v in timing.items()})
    if args.live_frames > 0:
        figures.update(_latency(args.live_frames, args.live_port, spec, args.seed))
    rows = [
        ["video", f"H.264 1280x720 @ {spec.fps:g} fps, {spec.target_count} targets, {n} frames"],
        ["runs of each figure below (alternated; the median shown)", args.rounds],
        ["decode MP4, PyAV (VideoFrameSource), frames/s", figures["decode_fps_pyav"]],
        ["  ... CPU ms/frame", figures["decode_cpu_ms_pyav"]],
        ["decode MP4, OpenCV VideoCapture (peer), frames/s", figures["decode_fps_opencv"]],
        ["  ... CPU ms/frame", figures["decode_cpu_ms_opencv"]],
        ["decode MCAP CompressedVideo, frames/s", figures["decode_fps_mcap"]],
        ["  ... CPU ms/frame", figures["decode_cpu_ms_mcap"]],
        ["whole engine over the MP4, frames/s", figures["replay_fps"]],
        ["  ... CPU ms/frame (both cores)", figures["replay_cpu_ms"]],
        [
            f"  ... of it the engine's thread (3x real time: <= {1e3 / (3 * spec.fps):.1f})",
            figures["replay_engine_cpu_ms"],
        ],
        ["  ... tracker threads (KCFParams.workers)", figures["tracker_workers"]],
        ["whole engine over the MP4, x real time (goal >= 3)", figures["replay_x_real_time"]],
    ]
    rows += [
        ["same with --out (JPEG recording), x real time", figures["replay_x_real_time_out"]],
        ["  ... CPU ms/frame of the engine's thread", figures["replay_engine_cpu_ms_out"]],
    ]
    if "same_result_1_thread" in figures:
        rows += [
            ["same on 1 tracker thread, x real time", figures["replay_x_real_time_1_thread"]],
            ["  ... CPU ms/frame of the engine's thread", figures["replay_engine_cpu_ms_1_thread"]],
            [
                "  ... same tracks, path and mission",
                "yes" if figures["same_result_1_thread"] else "NO",
            ],
        ]
    if args.live_frames > 0:
        rows += [
            ["live MPEG-TS/UDP 640x480 30 fps: frames measured", figures["live_frames"]],
            ["live send -> engine, median ms (goal < 100)", figures["live_latency_median_ms"]],
            ["live send -> engine, p95 ms", figures["live_latency_p95_ms"]],
            ["live frames dropped (newest kept)", figures["live_dropped"]],
        ]
    print_table(
        "Video: decode, replay and live latency (2-core machine)",
        ["", "value"],
        rows,
        explain={
            "value": "the figure the row names, in its unit: frames/s on the wall clock, CPU "
            "ms/frame of the whole process (both cores), ms of latency from send to the engine"
        },
    )
    write_json(args.json, figures)
    return 0
