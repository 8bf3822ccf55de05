"""A live H.264 sender over UDP (MPEG-TS or RTP) with PyAV, for tests, benchmarks and demos.

It is a real encoder and muxer (libx264 or libx265 into MPEG-TS, libx264 into RTP) writing UDP
datagrams to a port, paced to its frame rate on the wall clock, in a thread; `pause()` stalls it
(the receiver then hears nothing, as from a camera that froze) and `resume()` starts a fresh
stream, as a camera that restarts. It sends flat grey pictures, or `images` (a scene's frames,
played forward then backward so that nothing jumps when they run out). Each frame carries its
number in a row of black and white blocks (`stamp`), so a receiver can tell which frame it got
and, with `sent`, how long it took to arrive.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence

import av
import numpy as np

from pipeline.errors import ConfigError
from replay.video_encode import VIDEO_CODECS, check_codec, encoder_options


def stamp(image: np.ndarray, number: int, bits: int = 16) -> np.ndarray:
    """Write `number` into the image as a row of black/white 16x16 blocks (survives H.264)."""
    for b in range(bits):
        image[0:16, 16 * b : 16 * b + 16] = 255 if number >> b & 1 else 0
    return image


def read_stamp(image: np.ndarray, bits: int = 16) -> int:
    return sum(1 << b for b in range(bits) if image[4:12, 16 * b + 4 : 16 * b + 12].mean() > 128)


def back_and_forth(count: int, n: int) -> int:
    """The n-th index of 0, 1, ..., count-1, count-2, ..., 1, 0, 1, ...: a triangle wave."""
    if count < 2:
        return 0
    k = n % (2 * count - 2)
    return k if k < count else 2 * count - 2 - k


class Sender:
    """Encodes numbered frames and sends them to udp `host`:`port` as MPEG-TS or RTP.

    `codec` is "h264" or "h265" (MPEG-TS only: RTP here carries H.264); `images` (BGR, one
    size) are sent in place of flat grey pictures of `size`. `keyframes=False` drops every
    keyframe (and the parameter sets in it): a stream no decoder can start, for bad-input tests.
    """

    def __init__(
        self,
        port: int,
        *,
        host: str = "127.0.0.1",
        kind: str = "mpegts",
        fps: float = 30.0,
        size: tuple[int, int] = (320, 240),
        codec: str = "h264",
        images: Sequence[np.ndarray] = (),
        keyframes: bool = True,
    ) -> None:
        check_codec(codec)
        if kind == "rtp" and codec != "h264":
            raise ConfigError("the RTP sender carries H.264 only")
        self.host, self.port, self.kind, self.fps = host, port, kind, fps
        self.codec, self.images, self.keyframes = codec, images, keyframes
        self.size = (images[0].shape[1], images[0].shape[0]) if images else size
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

    def _open(self) -> av.container.OutputContainer:
        if self.kind == "rtp":
            return av.open(f"rtp://{self.host}:{self.port}", "w", format="rtp")
        url = f"udp://{self.host}:{self.port}?pkt_size=1316"
        # each frame's last datagram goes out with it, not with the next frame's first
        return av.open(url, "w", format="mpegts", options={"flush_packets": "1"})

    def _send(self) -> None:
        w, h = self.size
        n = 0
        while not self._stop.is_set():
            self._run.wait()
            if self._stop.is_set():
                return
            container = self._open()  # a fresh stream after each pause, as a camera restarts
            encoder = VIDEO_CODECS[self.codec][0]
            stream = container.add_stream(encoder, rate=round(self.fps))
            assert isinstance(stream, av.VideoStream)  # a video codec's stream
            stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
            stream.options = {**encoder_options(encoder, 15, 23), "preset": "ultrafast"}
            t0, k = time.monotonic(), 0
            while self._run.is_set() and not self._stop.is_set():
                image = stamp(self._picture(n), n)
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

    def _picture(self, n: int) -> np.ndarray:
        """Frame n's picture before its stamp (a copy: the stamp writes into it)."""
        if self.images:
            return self.images[back_and_forth(len(self.images), n)].copy()
        w, h = self.size
        return np.full((h, w, 3), (n * 8) % 200 + 30, np.uint8)
