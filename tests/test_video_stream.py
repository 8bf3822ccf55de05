"""Live video over loopback UDP, sent by a real encoder (PyAV): MPEG-TS and RTP/H.264.

Each test waits on frames or notices with timeouts; none asserts a speed (latency is measured by
`uavgcs bench replay --video`).
"""

from __future__ import annotations

import itertools
import queue
import threading

import numpy as np
import pytest
from waits import wait_until

from gcs.sim.process import free_udp_port
from pipeline.camera import FixedScale
from pipeline.engine import MissionEngine
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from pipeline.mission import run_mission
from pipeline.observe import TrackerObserver
from pipeline.types import Box
from pipeline.vehicle import KinematicVehicle
from replay.video_send import Sender, back_and_forth, read_stamp
from replay.video_stream import LiveVideoSource
from tests.video_fixtures import scene

GEO = FixedScale(0.25)


class Consumer:
    """Pulls the source in a thread, as the mission loop does, into a queue the test reads."""

    def __init__(self, source: LiveVideoSource) -> None:
        self.frames: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._pull, args=(source,), daemon=True)
        self._thread.start()

    def _pull(self, source: LiveVideoSource) -> None:
        for frame in source:
            self.frames.put(frame)

    def take(self, n: int, timeout_s: float = 20.0) -> list:
        return [self.frames.get(timeout=timeout_s) for _ in range(n)]

    def drain(self) -> None:
        while not self.frames.empty():
            self.frames.get_nowait()


@pytest.mark.parametrize("kind", ["mpegts", "rtp"])
def test_a_live_stream_reaches_the_engine(kind):
    port = free_udp_port()
    sender = Sender(port, kind=kind).start()
    source = LiveVideoSource(f"udp://127.0.0.1:{port}", georeference=GEO, stall_s=3.0)
    try:
        engine = MissionEngine(EngineConfig(), observer=TrackerObserver())
        frames = itertools.islice(source, 20)
        result = run_mission(frames, engine, KinematicVehicle(), targets=[Box(100, 100, 40, 40)])
    finally:
        source.close()
        sender.stop()
    assert result.frames == 20
    assert source.codec == "h264"
    assert source.connections == 1


def test_an_h265_stream_reaches_the_engine_with_the_pictures_sent():
    """H.265 in MPEG-TS (as newer cameras send): the scene's own pictures, tracked."""
    port = free_udp_port()
    pictures = [f.image for f in itertools.islice(iter(scene(1.0)), 30)]
    sender = Sender(port, codec="h265", images=pictures).start()
    source = LiveVideoSource(f"udp://127.0.0.1:{port}", georeference=GEO, stall_s=3.0)
    seen: list[np.ndarray] = []
    try:
        engine = MissionEngine(EngineConfig(), observer=TrackerObserver())
        frames = itertools.islice(source, 15)
        run_mission(
            frames,
            engine,
            KinematicVehicle(),
            targets=[Box(100, 100, 40, 40)],
            on_step=lambda frame, snap: seen.append(frame.image),
            read_ahead=False,
        )
    finally:
        source.close()
        sender.stop()
    assert source.codec == "hevc"
    assert len(seen) == 15
    for image in seen:  # each is the picture its stamp names: nearer than any other picture
        named = back_and_forth(len(pictures), read_stamp(image))
        far = [pictures[k] for k in range(len(pictures)) if abs(k - named) > 2]
        assert _difference(image, pictures[named]) < min(_difference(image, p) for p in far)


def _difference(received: np.ndarray, sent: np.ndarray) -> float:
    """Mean grey-level difference below the stamp's row."""
    return float(np.abs(received[16:].astype(int) - sent[16:]).mean())


def test_a_stalled_sender_gives_the_no_frames_message_and_recovers():
    port = free_udp_port()
    sender = Sender(port).start()
    notices: queue.Queue[str] = queue.Queue()
    source = LiveVideoSource(
        f"udp://127.0.0.1:{port}", georeference=GEO, stall_s=1.0, notice=notices.put
    )
    consumer = Consumer(source)
    try:
        before = consumer.take(10)
        while not notices.empty():  # a slow start is a stall too: not the one under test
            notices.get_nowait()
        sender.pause()
        stalled = notices.get(timeout=15.0)
        consumer.drain()
        sender.resume()
        back = notices.get(timeout=15.0)
        after = consumer.take(10)
    finally:
        source.close()
        sender.stop()
    assert stalled.startswith(f"no frames from udp://127.0.0.1:{port} for 1.")
    assert back.startswith(f"udp://127.0.0.1:{port}: frames again after")
    assert read_stamp(after[-1].image) > read_stamp(before[-1].image)  # newer frames, not old
    assert after[0].timestamp > before[-1].timestamp + 1.0
    assert source.report.stalls >= 1  # (the reader may reopen the stream or ride it through)


def test_the_queue_drops_the_oldest_frames_for_a_slow_consumer():
    port = free_udp_port()
    sender = Sender(port).start()
    source = LiveVideoSource(f"udp://127.0.0.1:{port}", georeference=GEO, stall_s=3.0)
    frames = iter(source)
    try:
        first = next(frames)
        # a consumer busy while 25 frames more than the one it will get arrive
        busy = wait_until(lambda: source.report.dropped >= 25, 10)
        late = next(frames)
    finally:
        source.close()
        sender.stop()
    assert busy, source.report
    assert read_stamp(late.image) - read_stamp(first.image) >= 25  # the newest, not the next


def test_a_stream_that_never_sends_a_keyframe_says_so():
    port = free_udp_port()
    sender = Sender(port, keyframes=False).start()
    notices: queue.Queue[str] = queue.Queue()
    source = LiveVideoSource(
        f"udp://127.0.0.1:{port}", georeference=GEO, stall_s=1.0, open_timeout_s=2.0,
        notice=notices.put,
    )  # fmt: skip
    Consumer(source)
    seen = []
    try:
        while not any("no keyframe" in n for n in seen):
            seen.append(notices.get(timeout=20.0))
    finally:
        source.close()
        sender.stop()
    assert seen[0].startswith("no frames from")
    assert source.report.frames == 0


def test_bad_stream_urls_are_clear_errors():
    with pytest.raises(ConfigError, match="udp://HOST:PORT"):
        LiveVideoSource("udp://:5600", georeference=GEO)
    with pytest.raises(ConfigError, match="not a stream URL"):
        LiveVideoSource("http://example.com/video", georeference=GEO)
