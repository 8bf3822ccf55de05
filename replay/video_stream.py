"""Frames from a live video stream (RTSP, MPEG-TS over UDP, RTP/H.264 over UDP), newest first.

A drone or a gimbal camera sends H.264 over RTSP or as RTP on UDP (QGroundControl listens on UDP
5600); encoders and test tools often send MPEG-TS over UDP. A reader thread opens the stream with
FFmpeg (PyAV), decodes it and hands over only the newest picture: one slot, which a new picture
overwrites (the older one is dropped and counted). A ground station must show the newest frame,
not fall behind a stream it cannot keep up with, and a consumer that fell behind gets the newest
at once, not the frames in between one at a time. When nothing arrives for `stall_s` the source
says so (the `notice` callback and the report) and keeps waiting; when the stream fails or ends,
the reader reconnects by itself.

URLs: `rtsp://HOST[:PORT]/PATH` (TCP transport), `udp://HOST:PORT` (listen on that address;
the payload is detected from the first datagram: MPEG-TS or RTP carrying H.264), and
`rtp://HOST:PORT` (RTP/H.264, without detection). Frame times are seconds on the monotonic clock
since the source started: the time each picture was decoded, which is the live clock the mission
loop runs on (a sender's timestamps restart with every reconnection).
"""

from __future__ import annotations

import contextlib
import math
import socket
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import av
import numpy as np

from pipeline.camera import Georeferencer
from pipeline.errors import ConfigError, SourceError
from pipeline.types import Frame
from replay.source_report import SourceReport
from replay.source_spec import STREAM_SCHEMES
from replay.video_source import av_reason, to_bgr

_RTP_SDP = """v=0
o=- 0 0 IN IP4 {host}
s=uavgcs live video
c=IN IP4 {host}
t=0 0
m=video {port} RTP/AVP 96
a=rtpmap:96 H264/90000
"""


def _udp_payload(host: str, port: int, timeout_s: float) -> str | None:
    """'mpegts' or 'rtp' from the first datagram at host:port (None: nothing came in time).

    An MPEG-TS packet starts with the sync byte 0x47; an RTP header with version 2 (top bits 10)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.settimeout(timeout_s)
        try:
            data = sock.recv(65536)
        except TimeoutError:
            return None
    if data[:1] == b"\x47":
        return "mpegts"
    if data and data[0] >> 6 == 2:
        return "rtp"
    return "unknown"


class LiveVideoSource:
    """Iterate it for the newest `Frame`s of a live stream until `close()`.

    A picture the consumer did not take before the next one was decoded is dropped and counted
    in `report.dropped`; `stall_s` is how long without a frame before the "no frames" notice;
    `reconnect_s` the wait between attempts to reopen a failed stream.
    """

    has_truth = False
    has_georef = False
    live = True  # the mission loop must not queue its frames (`run_mission(read_ahead=)`)
    frame_count = 0
    duration_s = 0.0
    start = 0.0
    origin_ns = 0

    def __init__(
        self,
        url: str,
        *,
        georeference: Georeferencer,
        stall_s: float = 2.0,
        open_timeout_s: float = 5.0,
        reconnect_s: float = 0.5,
        notice: Callable[[str], None] | None = None,
    ) -> None:
        parts = urlsplit(url)
        if parts.scheme.lower() not in STREAM_SCHEMES:
            raise ConfigError(f"{url!r} is not a stream URL ({', '.join(STREAM_SCHEMES)})")
        if parts.scheme.lower() in ("udp", "rtp") and (not parts.hostname or not parts.port):
            raise ConfigError(f"{url!r}: a UDP stream needs udp://HOST:PORT (e.g. 0.0.0.0:5600)")
        if not (stall_s > 0 and math.isfinite(stall_s)):
            raise ConfigError(f"a live stream needs a positive stall_s, got {stall_s}")
        self.url = url
        self.path = Path(url)  # for reports that name the source
        self.topic = url
        self.georeference = georeference
        self.stall_s = stall_s
        self.open_timeout_s, self.reconnect_s = open_timeout_s, reconnect_s
        self._notice = notice
        self.report = SourceReport()
        self.codec: str | None = None
        self.connections = 0  # times the stream was opened and gave a picture
        self.last_error: str | None = None
        self._newest: tuple[float, np.ndarray] | None = None  # (decode time, picture)
        self._ready = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()
        self._sdp_dir: tempfile.TemporaryDirectory[str] | None = None

    @property
    def georef_source(self) -> str:
        return self.georeference.description

    @property
    def metadata(self) -> dict[str, str]:
        return {"stream": self.url}

    def seek(self, seconds: float) -> None:
        raise ConfigError("a live stream cannot seek")

    def now(self) -> float:
        """Seconds on the source's clock (monotonic, since the source was made)."""
        return time.monotonic() - self._t0

    # -- consumer -------------------------------------------------------------------------------

    def __iter__(self) -> Iterator[Frame]:
        self._start_reader()
        stalled_since: float | None = None
        said: str | None = None  # the reason the last stall notice gave
        last = self.now()
        try:
            while not self._stop.is_set():
                item = self._take(min(self.stall_s, 0.25))
                if item is None:
                    waited = self.now() - last
                    if waited >= self.stall_s and stalled_since is None:
                        stalled_since, said = last, self.last_error
                        self.report.stalls += 1
                        self._say(self._stall_text(waited))
                    elif stalled_since is not None and self.last_error != said:
                        said = self.last_error  # still nothing, and now we know more of why
                        self._say(self._stall_text(waited))
                    continue
                t, image = item
                if stalled_since is not None:
                    self._say(f"{self.url}: frames again after {t - stalled_since:.1f} s")
                    stalled_since = None
                last = t
                h, w = image.shape[:2]
                frame = Frame(self.report.frames, t, image, self.georeference.georef(w, h, None))
                self.report.frames += 1
                yield frame
        finally:
            self.close()

    def _stall_text(self, waited: float) -> str:
        why = f" (last error: {self.last_error})" if self.last_error else ""
        return (
            f"no frames from {self.url} for {waited:.1f} s{why}: waiting, the stream "
            "reconnects by itself"
        )

    def _take(self, timeout: float) -> tuple[float, np.ndarray] | None:
        """The newest picture, waiting up to `timeout` for one (None: none came)."""
        with self._ready:
            if self._newest is None:
                self._ready.wait(timeout)
            newest, self._newest = self._newest, None
            return newest

    def _say(self, text: str) -> None:
        self.report.notes.append(text)
        if self._notice is not None:
            self._notice(text)

    def close(self) -> None:
        """Stop the reader (it notices within its read timeout) and wait for it."""
        self._stop.set()
        with self._ready:
            self._ready.notify_all()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=self.open_timeout_s + 2.0)
        if self._sdp_dir is not None:
            self._sdp_dir.cleanup()
            self._sdp_dir = None

    def __enter__(self) -> LiveVideoSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reader thread --------------------------------------------------------------------------

    def _start_reader(self) -> None:
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._read, name="live-video", daemon=True)
            self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                self._read_once()
            except SourceError as exc:
                self.last_error = str(exc)
            except av.ExitError:  # FFmpeg's read timeout
                self.last_error = f"no data for {max(self.stall_s, 1.0):g} s"
            except av.FFmpegError as exc:
                self.last_error = av_reason(exc)
            except OSError as exc:  # the UDP port is taken, the host unknown
                self.last_error = exc.strerror or str(exc)
            self._stop.wait(self.reconnect_s)

    def _read_once(self) -> None:
        target, fmt, options = self._open_args()
        if target is None:
            return
        timeout = (self.open_timeout_s, max(self.stall_s, 1.0))
        try:
            container = av.open(target, format=fmt, options=options, timeout=timeout)
        except av.FFmpegError as exc:
            raise SourceError(f"cannot open {self.url}: {av_reason(exc)}") from None
        try:
            if not container.streams.video:
                raise SourceError(f"{self.url} carries no video")
            stream = container.streams.video[0]
            stream.thread_type = "SLICE"  # frame threads would hold frames back: latency
            if stream.codec_context is None or not stream.codec_context.width:
                raise SourceError(
                    f"{self.url}: no decodable picture (no keyframe with the codec's "
                    "parameters arrived, or the codec is unknown)"
                )
            self.codec = stream.codec_context.name
            opened = False
            for packet in container.demux(stream):
                if self._stop.is_set():
                    return
                for picture in self._decode(packet):
                    if not opened:
                        opened, self.last_error = True, None
                        self.connections += 1
                    self._put(to_bgr(picture))
            self.last_error = f"{self.url}: the stream ended"
        finally:
            container.close()

    def _decode(self, packet: Any) -> list[av.VideoFrame]:
        try:
            return packet.decode()
        except av.FFmpegError:
            self.report.undecodable += 1
            return []

    def _put(self, image: np.ndarray) -> None:
        with self._ready:
            if self._newest is not None:
                self.report.dropped += 1  # not taken before this one came: too old now
            self._newest = (self.now(), image)
            self._ready.notify()

    def _open_args(self) -> tuple[str | None, str | None, dict[str, str]]:
        """What to hand FFmpeg for this URL: (target, format, options)."""
        # no codec low_delay flag: with a zero-latency sender (no B-frames) the decoder holds
        # nothing back anyway, and on a stream with B-frames the flag shows frames out of order
        low_delay = {
            "fflags": "nobuffer",
            "probesize": "32768",
            "analyzeduration": "200000",  # us: the first keyframe with its SPS is enough
        }
        parts = urlsplit(self.url)
        scheme = parts.scheme.lower()
        if scheme in ("rtsp", "rtsps"):
            return self.url, None, {**low_delay, "rtsp_transport": "tcp"}
        host, port = parts.hostname or "0.0.0.0", int(parts.port or 0)
        payload = "rtp" if scheme == "rtp" else _udp_payload(host, port, self.stall_s)
        if payload is None:
            self.last_error = f"nothing arrived on UDP {host}:{port}"
            return None, None, {}
        if payload == "mpegts":
            url = f"udp://{host}:{port}?reuse=1&overrun_nonfatal=1&fifo_size=50000"
            # each PES packet is one access unit (as FFmpeg, GStreamer and cameras put H.264 in
            # MPEG-TS) and goes to the decoder as it is: FFmpeg's parser would hold every frame
            # back until the next one starts, one frame interval (33 ms at 30 fps)
            return url, "mpegts", {**low_delay, "fflags": "nobuffer+noparse+nofillin"}
        if payload == "rtp":
            return (
                self._sdp(host, port),
                "sdp",
                {
                    **low_delay,
                    "protocol_whitelist": "file,udp,rtp",
                    "reorder_queue_size": "0",
                },
            )
        raise SourceError(f"UDP {host}:{port} carries neither MPEG-TS nor RTP")

    def _sdp(self, host: str, port: int) -> str:
        """An SDP file describing RTP/H.264 (payload 96) on host:port, as a drone sends it."""
        if self._sdp_dir is None:
            self._sdp_dir = tempfile.TemporaryDirectory(prefix="uavgcs-rtp-")
        path = Path(self._sdp_dir.name) / "stream.sdp"
        with contextlib.suppress(FileExistsError):
            path.write_text(_RTP_SDP.format(host=host, port=port))
        return str(path)
