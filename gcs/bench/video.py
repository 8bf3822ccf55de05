"""`uavgcs bench replay --video`: H.264 decoding, a replay of real-size video, live latency.

A synthetic scene at 1280x720, 30 fps with 5 targets is encoded once as an H.264 MP4 file and as
an MCAP recording of `foxglove.CompressedVideo`. Then, side by side:

- decode only, frames/s to BGR pixels: the MP4 through our `VideoFrameSource` (PyAV), the same
  MP4 through OpenCV's `VideoCapture` (the peer), and the MCAP through `McapFrameSource`;
- the whole engine over the MP4 (decode, KCF tracking of the 5 targets marked on the first frame,
  prediction, planning, the kinematic drone) as fast as it goes, as a multiple of real time;
- live latency: a PyAV sender streams 30 fps MPEG-TS over loopback UDP, each frame numbered in
  its pixels, and the time from its send to the engine step that gets it is measured per frame.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import tempfile
import time
from pathlib import Path

import cv2

from gcs.bench.report import print_table, write_json
from gcs.replay_run import run_replay
from pipeline.camera import FixedScale
from pipeline.engine import MissionEngine, Snapshot
from pipeline.engine_config import EngineConfig
from pipeline.mission import run_mission
from pipeline.observe import TrackerObserver
from pipeline.types import Box, Frame
from pipeline.vehicle import KinematicVehicle
from replay.mcap_source import McapFrameSource
from replay.mcap_writer import record_frames
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene
from replay.video_encode import write_video_file
from replay.video_send import Sender, read_stamp
from replay.video_source import VideoFrameSource
from replay.video_stream import LiveVideoSource


def _decode_rate(frames_of) -> tuple[int, float]:
    t0 = time.perf_counter()
    n = sum(1 for _ in frames_of())
    return n, n / (time.perf_counter() - t0)


def _opencv_frames(path: Path):
    cap = cv2.VideoCapture(str(path))
    try:
        while True:
            ok, image = cap.read()
            if not ok:
                return
            yield image
    finally:
        cap.release()


def _latency(frames: int, port: int) -> dict:
    """Send-to-engine-step latency of a 30 fps MPEG-TS stream over loopback, per frame."""
    sender = Sender(port, size=(1280, 720)).start()
    source = LiveVideoSource(f"udp://127.0.0.1:{port}", georeference=FixedScale(0.25))
    delays: list[float] = []

    def on_step(frame: Frame, snap: Snapshot) -> None:
        sent = sender.sent.get(read_stamp(frame.image))
        if sent is not None:
            delays.append(time.monotonic() - sent)

    engine = MissionEngine(EngineConfig(), observer=TrackerObserver())
    boxes = [Box(160.0 + 200.0 * k, 360.0, 48.0, 48.0) for k in range(5)]  # 5 tracks to update
    try:
        frames_in = itertools.islice(source, frames)
        run_mission(
            frames_in, engine, KinematicVehicle(), targets=boxes, on_step=on_step, read_ahead=False
        )
    finally:
        source.close()
        sender.stop()
    delays.sort()
    p95 = delays[min(len(delays) - 1, round(0.95 * (len(delays) - 1)))] if delays else None
    return {
        "live_frames": len(delays),
        "live_latency_median_ms": 1e3 * statistics.median(delays) if delays else None,
        "live_latency_p95_ms": 1e3 * p95 if p95 is not None else None,
        "live_latency_max_ms": 1e3 * delays[-1] if delays else None,
        "live_dropped": source.report.dropped,
    }


def run(args: argparse.Namespace) -> int:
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
        n, ours = _decode_rate(lambda: VideoFrameSource(mp4, georeference=geo))
        _, peer = _decode_rate(lambda: _opencv_frames(mp4))
        _, from_mcap = _decode_rate(lambda: McapFrameSource(mcap))
        figures.update(
            frames=n, decode_fps_pyav=ours, decode_fps_opencv=peer, decode_fps_mcap=from_mcap,
            mp4_mb=mp4.stat().st_size / 2**20, mcap_mb=mcap.stat().st_size / 2**20,
        )  # fmt: skip
        targets = [t.box for t in scene.frame(0).truth or () if t.in_frame]
        config = EngineConfig(drone_speed=spec.drone_speed_m_s)
        warm = VideoFrameSource(mp4, georeference=geo)
        run_replay(warm, config, targets=targets, max_frames=10)  # JIT-compiled kernels load here
        t0 = time.perf_counter()
        outcome = run_replay(VideoFrameSource(mp4, georeference=geo), config, targets=targets)
        elapsed = time.perf_counter() - t0
        frames = outcome.result.frames
        figures.update(
            replay_frames=frames,
            replay_fps=frames / elapsed,
            replay_x_real_time=frames / spec.fps / elapsed,
            targets_visited=outcome.result.summary.targets_visited,
        )
    if args.live_frames > 0:
        figures.update(_latency(args.live_frames, args.live_port))
    rows = [
        ["video", f"H.264 1280x720 @ {spec.fps:g} fps, {spec.target_count} targets, {n} frames"],
        ["decode MP4, PyAV (VideoFrameSource), frames/s", figures["decode_fps_pyav"]],
        ["decode MP4, OpenCV VideoCapture (peer), frames/s", figures["decode_fps_opencv"]],
        ["decode MCAP CompressedVideo, frames/s", figures["decode_fps_mcap"]],
        ["whole engine over the MP4, frames/s", figures["replay_fps"]],
        ["whole engine over the MP4, x real time (goal >= 3)", figures["replay_x_real_time"]],
    ]
    if args.live_frames > 0:
        rows += [
            ["live MPEG-TS/UDP 30 fps: frames measured", figures["live_frames"]],
            ["live send -> engine, median ms (goal < 100)", figures["live_latency_median_ms"]],
            ["live send -> engine, p95 ms", figures["live_latency_p95_ms"]],
            ["live frames dropped (newest kept)", figures["live_dropped"]],
        ]
    print_table("Video: decode, replay and live latency (2-core machine)", ["", "value"], rows)
    write_json(args.json, figures)
    return 0
