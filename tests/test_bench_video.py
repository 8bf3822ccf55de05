"""`uavgcs bench replay --video` decodes, replays and measures a live stream, and says so."""

from __future__ import annotations

import json
from pathlib import Path

from gcs.cli import main
from gcs.sim.process import free_udp_port


def test_bench_replay_video_writes_figures(tmp_path: Path, capsys):
    out = tmp_path / "video.json"
    argv = ["bench", "replay", "--video", "--frames", "30", "--live-frames", "15", "--workers", "2"]
    argv += ["--rounds", "2"]
    assert main([*argv, "--live-port", str(free_udp_port()), "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    assert figures["frames"] == figures["replay_frames"] == 30
    for key in ("decode_fps_pyav", "decode_fps_opencv", "decode_fps_mcap", "replay_x_real_time"):
        assert figures[key] > 0
    assert figures["rounds"] == 2  # each decoder and replay twice, alternated
    assert len(figures["decode_fps_pyav_runs"]) == len(figures["decode_fps_opencv_runs"]) == 2
    assert len(figures["replay_x_real_time_runs"]) == 2
    assert figures["replay_x_real_time"] in figures["replay_x_real_time_runs"]
    assert figures["tracker_workers"] == 2
    assert figures["same_result_1_thread"] is True  # the one-thread replay beside it agrees
    assert figures["replay_frames_1_thread"] == figures["replay_frames_out"] == 30
    assert figures["live_frames"] >= 10  # a frame or two may come before the stamp is readable
    assert figures["live_latency_median_ms"] > 0
    assert "OpenCV VideoCapture (peer)" in capsys.readouterr().out
