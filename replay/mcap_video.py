"""`foxglove.CompressedVideo` channels: H.264/H.265 access units (Annex B) -> BGR frames.

Foxglove's schema for camera video in MCAP carries one access unit per message, in Annex B
byte-stream form, `format` naming the codec ("h264" or "h265"); a keyframe carries its parameter
sets (SPS/PPS, and VPS for H.265). A decoder is stateful, so one `VideoChannelDecoder` per
channel is fed messages in log-time order and gives back decoded pictures tagged with the log
time of the message they came from (a decoder with frame threads or B-frames may return them a
few messages later, in presentation order).

Decoding starts at the first keyframe: what precedes it references pictures the stream never
had, so it is skipped and counted (`skipped_before_keyframe`) and the source says how many.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Callable
from typing import Any

import av
import numpy as np
from mcap.records import Channel, Schema
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders

from pipeline.errors import SourceError
from replay.video_source import to_bgr

VIDEO_SCHEMA = "foxglove.CompressedVideo"
# CompressedVideo `format` -> FFmpeg decoder
VIDEO_FORMATS = {"h264": "h264", "h265": "hevc"}


def nal_types(data: bytes, codec: str) -> list[int]:
    """The NAL unit types of an Annex B access unit (start codes 00 00 01 / 00 00 00 01)."""
    types = []
    i = data.find(b"\x00\x00\x01")
    while i != -1 and i + 3 < len(data):
        header = data[i + 3]
        # H.264: nal_unit_type is the low 5 bits; H.265: bits 1..6 of the first header byte
        types.append(header & 0x1F if codec == "h264" else (header >> 1) & 0x3F)
        i = data.find(b"\x00\x00\x01", i + 3)
    return types


def is_keyframe(data: bytes, codec: str) -> bool:
    """An access unit a decoder can start from: H.264 IDR (type 5); H.265 IRAP (types 16-23)."""
    types = nal_types(data, codec)
    if codec == "h264":
        return 5 in types
    return any(16 <= t <= 23 for t in types)


def video_message(schema: Schema | None, channel: Channel, data: bytes) -> tuple[str, bytes]:
    """(format, access unit) of one CompressedVideo message; ('', b'') when it does not parse."""
    try:
        msg = _parser(schema, channel)(data)
        return str(msg["format"]).lower(), bytes(msg["data"])
    except Exception:  # the decoder libraries raise their own types on bad bytes
        return "", b""


def _parser(schema: Schema | None, channel: Channel) -> Callable[[bytes], dict[str, Any]]:
    """bytes -> {"format": str, "data": bytes} for protobuf or JSON CompressedVideo."""
    if channel.message_encoding == "json":

        def parse_json(data: bytes) -> dict[str, Any]:
            msg = json.loads(data)
            return {"format": msg.get("format", ""), "data": base64.b64decode(msg["data"])}

        return parse_json
    if channel.message_encoding == "protobuf" and schema is not None:
        decode = ProtobufDecoders().decoder_for("protobuf", schema)
        if decode is not None:

            def parse_proto(data: bytes) -> dict[str, Any]:
                msg = decode(data)
                return {"format": msg.format, "data": msg.data}

            return parse_proto
    raise SourceError(
        f"topic {channel.topic}: {VIDEO_SCHEMA} in message encoding "
        f"{channel.message_encoding!r} cannot be decoded (protobuf or json)"
    )


class VideoChannelDecoder:
    """Feeds one channel's access units to FFmpeg; pictures come out tagged with log times."""

    def __init__(self, schema: Schema | None, channel: Channel) -> None:
        self.topic = channel.topic
        self._parse = _parser(schema, channel)
        self.codec: str | None = None  # the channel's format, from its first message
        self._ctx: Any = None
        self.started_at: int | None = None  # log time of the first keyframe
        self.skipped_before_keyframe = 0
        self.undecodable = 0
        self.unsupported: dict[str, int] = {}  # format -> messages skipped

    def feed(self, log_time: int, data: bytes) -> list[tuple[int, np.ndarray]]:
        """One message in; whatever pictures the decoder finished, as (log time, BGR image)."""
        try:
            msg = self._parse(data)
        except Exception:  # each decoder library raises its own types on bad bytes
            self.undecodable += 1
            return []
        fmt, payload = str(msg["format"]).lower(), bytes(msg["data"])
        if fmt not in VIDEO_FORMATS:
            self.unsupported[fmt] = self.unsupported.get(fmt, 0) + 1
            return []
        if self._ctx is None:
            if not is_keyframe(payload, fmt):
                self.skipped_before_keyframe += 1
                return []
            self._open(fmt, log_time)
        elif fmt != self.codec:
            self.unsupported[f"{fmt} (after {self.codec})"] = 1 + self.unsupported.get(fmt, 0)
            return []
        packet = av.Packet(payload)
        packet.pts = packet.dts = log_time
        return self._decode(packet)

    def flush(self) -> list[tuple[int, np.ndarray]]:
        """The pictures the decoder still holds, at the end of the stream."""
        if self._ctx is None:
            return []
        pictures = self._decode(None)
        self._ctx = None
        return pictures

    def _open(self, fmt: str, log_time: int) -> None:
        self.codec, self.started_at = fmt, log_time
        self._ctx = av.CodecContext.create(VIDEO_FORMATS[fmt], "r")
        self._ctx.thread_type = "AUTO"  # frame threads: pictures come back a few packets later

    def _decode(self, packet: av.Packet | None) -> list[tuple[int, np.ndarray]]:
        try:
            pictures = self._ctx.decode(packet)
        except av.FFmpegError:
            self.undecodable += 1
            return []
        return [(int(p.pts), to_bgr(p)) for p in pictures if p.pts is not None]

    def notes(self, describe_time: Callable[[int], str]) -> list[str]:
        """What was left out, in operator words (`describe_time` turns a log time into text)."""
        out = []
        if self.skipped_before_keyframe:
            where = (
                f"decoding starts at the first keyframe, {describe_time(self.started_at)}"
                if self.started_at is not None
                else "the channel has no keyframe, so nothing could be decoded"
            )
            out.append(
                f"{self.topic}: {self.skipped_before_keyframe} frame(s) before the first "
                f"keyframe were skipped ({where})"
            )
        elif self.started_at is None and not self.unsupported:
            out.append(f"{self.topic}: the channel has no keyframe, so nothing could be decoded")
        for fmt, count in self.unsupported.items():
            out.append(
                f"{self.topic}: {count} message(s) in video format {fmt!r} were skipped "
                f"(supported: {', '.join(VIDEO_FORMATS)})"
            )
        return out
