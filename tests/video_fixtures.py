"""Video written in the test: synthetic frames encoded by PyAV, and live senders over loopback UDP.

The sender is a real encoder and muxer (libx264 into MPEG-TS or RTP) writing UDP datagrams to a
port on 127.0.0.1, paced to its frame rate on the wall clock, in a thread the test starts and
stops; `pause()` stalls it (the receiver then hears nothing, as from a camera that froze).
"""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import av
import numpy as np

from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene
from replay.video_encode import encoder_options, write_video_file


def scene(seconds: float = 2.0, scenario: str = "paper-multi", seed: int = 0) -> SyntheticScene:
    return SyntheticScene(load_scenario(scenario).replace(duration_s=seconds), seed=seed)


def scene_video(path: Path, seconds: float = 2.0, **kwargs) -> SyntheticScene:
    """An MP4 (or any suffix) of a synthetic scene; returns the scene it shows."""
    s = scene(seconds)
    write_video_file(path, s, s.spec.fps, **kwargs)
    return s


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def stamp(image: np.ndarray, number: int, bits: int = 16) -> np.ndarray:
    """Write `number` into the image as a row of black/white 16x16 blocks (survives H.264)."""
    for b in range(bits):
        image[0:16, 16 * b : 16 * b + 16] = 255 if number >> b & 1 else 0
    return image


def read_stamp(image: np.ndarray, bits: int = 16) -> int:
    return sum(1 << b for b in range(bits) if image[4:12, 16 * b + 4 : 16 * b + 12].mean() > 128)


class Sender:
    """Encodes numbered frames and sends them to udp 127.0.0.1:`port` as MPEG-TS or RTP."""

    def __init__(
        self, port: int, *, kind: str = "mpegts", fps: float = 30.0, size=(320, 240),
        keyframes: bool = True,
    ) -> None:  # fmt: skip
        self.port, self.kind, self.fps, self.size, self.keyframes = port, kind, fps, size, keyframes
        self.sent: dict[int, float] = {}  # frame number -> monotonic time it went out
        self._run = threading.Event()
        self._run.set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._send, daemon=True)

    def start(self) -> Sender:
        self._thread.start()
        return self

    def pause(self) -> None:
        self._run.clear()

    def resume(self) -> None:
        self._run.set()

    def stop(self) -> None:
        self._stop.set()
        self._run.set()
        self._thread.join(timeout=10)

    def _open(self):
        if self.kind == "rtp":
            return av.open(f"rtp://127.0.0.1:{self.port}", "w", format="rtp")
        return av.open(f"udp://127.0.0.1:{self.port}?pkt_size=1316", "w", format="mpegts")

    def _send(self) -> None:
        w, h = self.size
        n = 0
        while not self._stop.is_set():
            self._run.wait()
            if self._stop.is_set():
                return
            container = self._open()  # a fresh stream after each pause, as a camera restarts
            stream = container.add_stream("libx264", rate=round(self.fps))
            stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
            stream.options = encoder_options("libx264", 15, 23)
            t0, k = time.monotonic(), 0
            while self._run.is_set() and not self._stop.is_set():
                image = stamp(np.full((h, w, 3), (n * 8) % 200 + 30, np.uint8), n)
                picture = av.VideoFrame.from_ndarray(image, format="bgr24")
                picture.pts = k
                packets = stream.encode(picture)
                if not self.keyframes:
                    packets = [p for p in packets if not p.is_keyframe]
                self.sent[n] = time.monotonic()
                container.mux(packets)
                n, k = n + 1, k + 1
                delay = t0 + k / self.fps - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            container.close()
