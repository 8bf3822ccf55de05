"""What a `--source` string names, told from the string alone (no heavy imports: `--help` uses it).

A recording ends in `.mcap`, a video file has a video container's suffix, a live stream is a URL
with a streaming scheme. `replay.open_source` opens them.
"""

from __future__ import annotations

from pathlib import Path
from urllib.parse import urlsplit

VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov", ".mkv", ".webm", ".avi", ".ts", ".h264", ".h265")
STREAM_SCHEMES = ("rtsp", "rtsps", "udp", "rtp")
SPEC_HELP = (
    "FILE.mcap, a video file ("
    + ", ".join(VIDEO_SUFFIXES)
    + ") or a live stream URL ("
    + ", ".join(f"{s}://" for s in STREAM_SCHEMES)
    + ", e.g. udp://0.0.0.0:5600)"
)


def is_video_file(spec: str) -> bool:
    return Path(spec).suffix.lower() in VIDEO_SUFFIXES


def is_stream_url(spec: str) -> bool:
    return urlsplit(spec).scheme.lower() in STREAM_SCHEMES


def is_file_source(spec: str) -> bool:
    """A recording, a video file or a stream: everything `open_source` opens."""
    return spec.endswith(".mcap") or is_video_file(spec) or is_stream_url(spec)
