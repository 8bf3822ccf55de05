"""The project's channels: topic names, their schemas, and truth/georeference codecs.

The recorder writes these channels, the frame source reads them back and the live Foxglove view
(`gcs.live_view`) streams them, so all share one definition here: a `ChannelSpec` per topic
(topic, schema name, encoding and bytes, message encoding), which an MCAP writer registers and
the live server advertises alike. Every project channel is JSON with a `jsonschema` schema, which
Foxglove shows without setup; camera, annotations and map channels use Foxglove's published
protobuf schemas (see `replay.mcap_writer`).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import json
import math
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from google.protobuf.message import Message as ProtoMessage
from mcap_protobuf.schema import build_file_descriptor_set

from pipeline.types import Box, Georeference, HomePoint, Telemetry, TruthTarget

IMAGE_TOPIC = "/camera/image"
ANNOTATIONS_TOPIC = "/camera/annotations"
SCENE_TOPIC = "/scene"
TF_TOPIC = "/tf"
LOCATION_PREFIX = "/map/"
PROJECT_PREFIX = "/uavgcs/"
GEOREF_TOPIC = PROJECT_PREFIX + "georeference"
TRUTH_TOPIC = PROJECT_PREFIX + "truth"
METADATA_NAME = "uavgcs"
# the JSON channels under PROJECT_PREFIX a mission step writes (`replay.mcap_steps`)
STEP_JSON_TOPICS = ("telemetry", "plan", "events", "mission")

CAMERA_FRAME_ID = "camera"
LOCAL_FRAME_ID = "local"  # east-north-up metres around the home point
DRONE_FRAME_ID = "drone"

_NUMBER = {"type": "number"}
_PAIR = {"type": "array", "items": _NUMBER, "minItems": 2, "maxItems": 2}
_BOX = {"type": "array", "items": _NUMBER, "minItems": 4, "maxItems": 4}

_GEOREF_SCHEMA = {
    "title": "uavgcs.Georeference",
    "description": "Pixel -> local ground metres (east, north) homography around the home point",
    "type": "object",
    "properties": {
        "pixel_to_ground": {
            "type": "array",
            "items": {"type": "array", "items": _NUMBER, "minItems": 3, "maxItems": 3},
            "minItems": 3,
            "maxItems": 3,
        },
        "home": {
            "type": "object",
            "properties": {"lat_deg": _NUMBER, "lon_deg": _NUMBER, "alt_m": _NUMBER},
            "required": ["lat_deg", "lon_deg", "alt_m"],
        },
    },
    "required": ["pixel_to_ground", "home"],
}

_TRUTH_SCHEMA = {
    "title": "uavgcs.Truth",
    "description": "Ground truth of every target in the image frame logged at the same time",
    "type": "object",
    "properties": {
        "targets": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "id": {"type": "integer"},
                    "box": _BOX,
                    "velocity_px": _PAIR,
                    "position_m": _PAIR,
                    "velocity_m": _PAIR,
                    "in_frame": {"type": "boolean"},
                    "occluded": _NUMBER,
                },
                "required": ["id", "box", "in_frame"],
            },
        }
    },
    "required": ["targets"],
}

_PLAN_SCHEMA = {
    "title": "uavgcs.Plan",
    "description": "The planned closed tour: start -> every target once -> start",
    "type": "object",
    "properties": {
        "order": {"type": "array", "items": {"type": "integer"}},
        "waypoints": {"type": "array", "items": _PAIR},
        "length_m": _NUMBER,
    },
}

_EVENT_SCHEMA = {
    "title": "uavgcs.Event",
    "description": "Something the mission engine did or noticed",
    "type": "object",
    "properties": {"kind": {"type": "string"}, "message": {"type": "string"}},
    "required": ["kind"],
}

_JSON_TYPES = {float: "number", int: "integer", bool: "boolean", str: "string"}


@dataclass(frozen=True)
class ChannelSpec:
    """Everything a sink needs to declare a channel: the MCAP Schema + Channel records' fields,
    and what a Foxglove WebSocket server advertises."""

    topic: str
    schema_name: str
    schema_encoding: str  # "protobuf" (a FileDescriptorSet) or "jsonschema"
    schema_data: bytes
    message_encoding: str  # "protobuf" or "json"


class ChannelSink(Protocol):
    """Where a recorder's messages go besides its file (the live view)."""

    @property
    def active(self) -> bool:
        """Whether anyone takes any channel now."""
        ...

    def declare(self, spec: ChannelSpec) -> None:
        """Make the channel known before its first message (a live view advertises it)."""
        ...

    def wants(self, topic: str) -> bool:
        """Whether anyone takes `topic` now: messages nobody takes need not be built."""
        ...

    def write(self, spec: ChannelSpec, log_time_ns: int, data: bytes) -> None: ...


@functools.cache
def proto_spec(topic: str, cls: type[ProtoMessage]) -> ChannelSpec:
    """A channel of protobuf messages `cls`, its schema the FileDescriptorSet of its file."""
    descriptors = build_file_descriptor_set(cls).SerializeToString()
    return ChannelSpec(topic, cls.DESCRIPTOR.full_name, "protobuf", descriptors, "protobuf")


@functools.cache
def json_spec(topic: str) -> ChannelSpec:
    """A project JSON channel, with its JSON schema (`schema_for`)."""
    schema = schema_for(topic)
    data = json.dumps(schema, separators=(",", ":")).encode()
    return ChannelSpec(topic, schema["title"], "jsonschema", data, "json")


def _dataclass_schema(cls: type, title: str, description: str) -> dict[str, Any]:
    """A JSON schema from a dataclass's fields, so telemetry's schema never drifts from the type."""
    hints = typing.get_type_hints(cls)
    props: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if typing.get_origin(hint) is tuple:
            props[f.name] = {"type": "array", "items": _NUMBER}
        else:  # non-finite floats are written as null (JSON has no NaN)
            props[f.name] = {"type": [_JSON_TYPES[hint], "null"]}
    return {"title": title, "description": description, "type": "object", "properties": props}


JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    GEOREF_TOPIC: _GEOREF_SCHEMA,
    TRUTH_TOPIC: _TRUTH_SCHEMA,
    PROJECT_PREFIX + "plan": _PLAN_SCHEMA,
    PROJECT_PREFIX + "events": _EVENT_SCHEMA,
    PROJECT_PREFIX + "telemetry": _dataclass_schema(
        Telemetry, "uavgcs.Telemetry", "What the vehicle reports, in local ground metres"
    ),
}


def project_topic(name: str) -> str:
    """`plan` -> `/uavgcs/plan`; a name that already is a topic is kept."""
    return name if name.startswith("/") else PROJECT_PREFIX + name


def schema_for(topic: str) -> dict[str, Any]:
    """The JSON schema of a project topic; other topics get a permissive object schema."""
    name = topic.rsplit("/", 1)[-1]
    return JSON_SCHEMAS.get(topic, {"title": f"uavgcs.{name}", "type": "object"})


def json_ready(value: Any) -> Any:
    """Plain JSON values: dataclasses and numpy values unpacked, NaN/inf as null."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: json_ready(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, enum.Enum):
        return json_ready(value.value)
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value


def encode_json(obj: Any) -> bytes:
    return json.dumps(json_ready(obj), separators=(",", ":"), allow_nan=False).encode()


def georef_to_json(georef: Georeference) -> dict[str, Any]:
    h = georef.home
    return {
        "pixel_to_ground": georef.as_list(),
        "home": {"lat_deg": h.lat_deg, "lon_deg": h.lon_deg, "alt_m": h.alt_m},
    }


def georef_from_json(obj: Mapping[str, Any]) -> Georeference:
    """Raises ValueError (or KeyError/TypeError) on a malformed message; the caller words it."""
    home = obj.get("home") or {}
    return Georeference(
        obj["pixel_to_ground"],
        HomePoint(float(home["lat_deg"]), float(home["lon_deg"]), float(home["alt_m"]))
        if home
        else HomePoint(),
    )


def truth_to_json(truth: Sequence[TruthTarget]) -> dict[str, Any]:
    return {
        "targets": [
            {
                "id": t.target_id,
                "box": list(t.box.as_tuple()),
                "velocity_px": list(t.velocity_px),
                "position_m": list(t.position_m),
                "velocity_m": list(t.velocity_m),
                "in_frame": t.in_frame,
                "occluded": t.occluded,
            }
            for t in truth
        ]
    }


def truth_from_json(obj: Mapping[str, Any]) -> tuple[TruthTarget, ...]:
    """Raises ValueError (or KeyError/TypeError) on a malformed message; the caller words it."""

    def pair(item: Mapping[str, Any], key: str) -> tuple[float, float]:
        a, b = item.get(key) or (0.0, 0.0)
        return (float(a), float(b))

    return tuple(
        TruthTarget(
            target_id=int(item["id"]),
            box=Box(*(float(v) for v in item["box"])),
            velocity_px=pair(item, "velocity_px"),
            position_m=pair(item, "position_m"),
            velocity_m=pair(item, "velocity_m"),
            in_frame=bool(item["in_frame"]),
            occluded=float(item.get("occluded", 0.0)),
        )
        for item in obj["targets"]
    )
