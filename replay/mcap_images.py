"""Image messages of an MCAP channel -> BGR uint8 pixels (video channels: `replay.mcap_video`).

Four schemas carry camera frames in the recordings operators keep: Foxglove's CompressedImage and
RawImage (protobuf or JSON), and ROS 2's sensor_msgs CompressedImage and Image (CDR). Compressed
payloads go through OpenCV's decoder (JPEG, PNG, WebP); raw payloads are reshaped by their row
stride and converted from rgb8/bgr8/mono8 (and the 4-channel variants) to BGR.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
from mcap.records import Channel, Schema
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders
from mcap_ros2.decoder import DecoderFactory as Ros2Decoders

from pipeline.errors import SourceError
from replay.mcap_video import VIDEO_SCHEMA

# schema name -> payload kind ("compressed" or "raw")
IMAGE_SCHEMAS: dict[str, str] = {
    "foxglove.CompressedImage": "compressed",
    "foxglove.RawImage": "raw",
    "sensor_msgs/msg/CompressedImage": "compressed",
    "sensor_msgs/msg/Image": "raw",
}

# raw pixel encoding -> (channels, OpenCV conversion to BGR or None when already BGR)
RAW_ENCODINGS: dict[str, tuple[int, int | None]] = {
    "bgr8": (3, None),
    "rgb8": (3, cv2.COLOR_RGB2BGR),
    "mono8": (1, cv2.COLOR_GRAY2BGR),
    "8UC1": (1, cv2.COLOR_GRAY2BGR),
    "8UC3": (3, None),
    "bgra8": (4, cv2.COLOR_BGRA2BGR),
    "rgba8": (4, cv2.COLOR_RGBA2BGR),
}

_ROS_HEADER = """
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
"""
# The two standard definitions, for writers that leave a ROS 2 schema's text empty (some do).
_ROS_DEFINITIONS = {
    "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n"
    + _ROS_HEADER,
    "sensor_msgs/msg/Image": "std_msgs/Header header\nuint32 height\nuint32 width\n"
    "string encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n" + _ROS_HEADER,
}


# every schema a frame source reads: the still images above, and H.264/H.265 video
FRAME_SCHEMAS = (*IMAGE_SCHEMAS, VIDEO_SCHEMA)


class ImageDecodeError(Exception):
    """One message's pixels cannot be decoded; the source skips the frame and counts it."""


def is_image_channel(schema: Schema | None, channel: Channel) -> bool:
    """A channel the project can use as video: a known image schema in a decodable encoding."""
    if schema is not None and schema.name == VIDEO_SCHEMA:
        return channel.message_encoding in ("protobuf", "json")
    return (
        schema is not None
        and schema.name in IMAGE_SCHEMAS
        and channel.message_encoding in ("protobuf", "json", "cdr")
    )


class ImageDecoder:
    """Decodes the messages of one image channel; built once per channel."""

    def __init__(self, schema: Schema | None, channel: Channel) -> None:
        if schema is None or schema.name not in IMAGE_SCHEMAS:
            name = schema.name if schema else "no schema"
            raise SourceError(
                f"topic {channel.topic} carries {name}, which is not an image "
                f"(supported: {', '.join(IMAGE_SCHEMAS)})"
            )
        self.topic = channel.topic
        self.kind = IMAGE_SCHEMAS[schema.name]
        try:
            self._parse = _payload_parser(schema, channel)
        except SourceError:
            raise
        except Exception as exc:  # protobuf and ROS 2 raise their own types on a bad schema
            raise SourceError(
                f"topic {channel.topic}: its schema {schema.name} does not parse "
                f"({type(exc).__name__}: {exc})"
            ) from exc

    def decode(self, data: bytes) -> np.ndarray:
        """BGR uint8 HxWx3; ImageDecodeError for damaged bytes, SourceError for unknown pixels."""
        try:
            msg = self._parse(data)
        except Exception as exc:  # each decoder library raises its own types on bad bytes
            raise ImageDecodeError(f"message does not parse: {exc}") from exc
        if self.kind == "compressed":
            return decode_compressed(_field(msg, "data"))
        return decode_raw(
            width=int(_field(msg, "width")),
            height=int(_field(msg, "height")),
            encoding=str(_field(msg, "encoding")),
            step=int(_field(msg, "step") or 0),
            data=_field(msg, "data"),
            topic=self.topic,
        )


def _payload_parser(schema: Schema, channel: Channel) -> Callable[[bytes], Any]:
    encoding = channel.message_encoding
    parser: Callable[[bytes], Any] | None = None
    if encoding == "json":
        parser = json.loads
    elif encoding == "protobuf":
        parser = ProtobufDecoders().decoder_for(encoding, schema)
    elif encoding == "cdr":
        if not schema.data and schema.name in _ROS_DEFINITIONS:
            schema = Schema(
                id=schema.id,
                name=schema.name,
                encoding="ros2msg",
                data=_ROS_DEFINITIONS[schema.name].encode(),
            )
        parser = Ros2Decoders().decoder_for(encoding, schema)
    if parser is None:
        raise SourceError(
            f"topic {channel.topic}: {schema.name} in message encoding {encoding!r} with schema "
            f"encoding {schema.encoding!r} cannot be decoded (protobuf, json or cdr/ros2msg)"
        )
    return parser


def _field(msg: Any, name: str) -> Any:
    """A field of a protobuf/ROS object or a JSON dict; JSON carries bytes as base64."""
    if isinstance(msg, dict):
        if name not in msg:
            raise ImageDecodeError(f"JSON image message has no {name!r} field")
        value = msg[name]
        return base64.b64decode(value, validate=True) if name == "data" else value
    return getattr(msg, name)


def decode_compressed(data: bytes) -> np.ndarray:
    """JPEG/PNG/WebP bytes -> BGR; OpenCV sniffs the content, so the format string is advisory."""
    buf = np.frombuffer(data, dtype=np.uint8)
    image = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
    if image is None:
        raise ImageDecodeError(f"{len(data)} bytes of compressed image do not decode")
    return image


def decode_raw(
    *, width: int, height: int, encoding: str, step: int, data: bytes, topic: str
) -> np.ndarray:
    """Rows of `step` bytes (padding allowed) of `encoding` pixels -> BGR."""
    if encoding not in RAW_ENCODINGS:
        raise SourceError(
            f"topic {topic}: raw image encoding {encoding!r} is not supported "
            f"(supported: {', '.join(RAW_ENCODINGS)})"
        )
    channels, conversion = RAW_ENCODINGS[encoding]
    row = width * channels
    step = step or row
    if width <= 0 or height <= 0 or step < row:
        raise ImageDecodeError(f"raw image of {width}x{height} with step {step} is malformed")
    if len(data) < step * height:
        raise ImageDecodeError(f"raw image needs {step * height} bytes, message has {len(data)}")
    rows = np.frombuffer(data, dtype=np.uint8, count=step * height).reshape(height, step)
    pixels = rows[:, :row].reshape(height, width, channels)
    if conversion is None:
        return np.ascontiguousarray(pixels)
    return cv2.cvtColor(pixels, conversion)
