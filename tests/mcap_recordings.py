"""Small MCAP recordings for the MCAP tests, written the way other tools write them.

Each helper writes one file with a known content so a test can compare what the frame source
returns with what went in: Foxglove images in protobuf and JSON, ROS 2 images in CDR, files with
and without an index, and files whose bytes a test then damages.
"""

from __future__ import annotations

import base64
import io
import json
import time
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer
from mcap_protobuf.schema import register_schema
from mcap_ros2.writer import Writer as Ros2Writer

from pipeline.geodesy import LocalFrame
from pipeline.types import Telemetry
from replay.mcap_writer import MissionRecorder
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene

ROS_HEADER = """
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
"""
ROS_COMPRESSED = "std_msgs/Header header\nstring format\nuint8[] data\n" + ROS_HEADER
ROS_IMAGE = (
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
    "uint8 is_bigendian\nuint32 step\nuint8[] data\n" + ROS_HEADER
)
EPOCH_NS = 1_700_000_000_000_000_000  # recordings from other tools carry wall-clock times


def small_scene(frames: int = 12, drift: tuple[float, float] = (0.0, 0.0)) -> SyntheticScene:
    """A 160x120 synthetic scene: quick to render, with truth and a (drifting) georeference."""
    spec = load_scenario("paper-multi").replace(
        width=160, height=120, home_px=(80.0, 100.0), camera_drift_px_s=drift
    )
    return SyntheticScene(spec.replace(duration_s=frames / spec.fps), seed=3)


def pattern_image(index: int, h: int = 24, w: int = 32) -> np.ndarray:
    """A BGR image whose pixels tell frames apart (and that PNG stores losslessly)."""
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([(x * 7 + index) % 256, (y * 11) % 256, (x + y + 40 * index) % 256], axis=-1)
    return img.astype(np.uint8)


def png(img: np.ndarray) -> bytes:
    return cv2.imencode(".png", img)[1].tobytes()


def mcap_writer(path: Path, *, indexed: bool = True, compressed: bool = True) -> Writer:
    """An mcap Writer started on `path`; unindexed files have no summary at all."""
    writer = Writer(
        str(path),
        compression=CompressionType.ZSTD if compressed else CompressionType.NONE,
        index_types=IndexType.ALL if indexed else IndexType.NONE,
        repeat_channels=indexed,
        repeat_schemas=indexed,
        use_statistics=indexed,
        use_summary_offsets=indexed,
        chunk_size=4096,  # several chunks even for a few small frames
    )
    writer.start(profile="", library="tests")
    return writer


def foxglove_recording(
    path: Path,
    *,
    kind: str = "compressed",
    encoding: str = "protobuf",
    frames: int = 5,
    times_ns: Sequence[int] | None = None,
    payloads: dict[int, bytes] | None = None,
    indexed: bool = True,
    compressed: bool = True,
    topic: str = "/cam",
    raw_encoding: str = "bgr8",
) -> list[np.ndarray]:
    """Frames as foxglove.CompressedImage (PNG) or foxglove.RawImage (`raw_encoding`, rows padded
    by 3 bytes) in protobuf or JSON; `payloads` replaces chosen frames' bytes. Returns the images.
    """
    times = (
        list(times_ns)
        if times_ns is not None
        else [EPOCH_NS + i * 100_000_000 for i in range(frames)]
    )
    images = [pattern_image(i) for i in range(len(times))]
    writer = mcap_writer(path, indexed=indexed, compressed=compressed)
    cls = CompressedImage if kind == "compressed" else RawImage
    if encoding == "protobuf":
        schema_id = register_schema(writer, cls)
    else:
        schema_id = writer.register_schema(cls.DESCRIPTOR.full_name, "jsonschema", b"{}")
    channel_id = writer.register_channel(topic, encoding, schema_id)
    for i, (t, img) in enumerate(zip(times, images, strict=True)):
        fields = _image_fields(kind, img, raw_encoding)
        if encoding == "protobuf":
            data = cls(**fields).SerializeToString()
        else:
            fields["data"] = base64.b64encode(fields["data"]).decode()
            data = json.dumps(fields).encode()
        if payloads and i in payloads:
            data = payloads[i]
        writer.add_message(channel_id, log_time=t, data=data, publish_time=t)
    writer.finish()
    return images


def _image_fields(kind: str, img: np.ndarray, raw_encoding: str) -> dict:
    if kind == "compressed":
        return {"frame_id": "cam", "format": "png", "data": png(img)}
    pixels = {
        "bgr8": img,
        "rgb8": img[:, :, ::-1],
        "mono8": img[:, :, :1],
    }.get(raw_encoding, img)
    h, w, c = pixels.shape
    padded = np.zeros((h, w * c + 3), np.uint8)
    padded[:, : w * c] = pixels.reshape(h, w * c)
    return {
        "frame_id": "cam",
        "width": w,
        "height": h,
        "encoding": raw_encoding,
        "step": w * c + 3,
        "data": padded.tobytes(),
    }


def ros2_recording(
    path: Path, *, kind: str = "compressed", frames: int = 4, schema_text: bool = True
) -> list[np.ndarray]:
    """ROS 2 sensor_msgs CompressedImage (PNG) or Image (rgb8) in CDR; `schema_text=False` leaves
    the schema's definition empty, as some writers do."""
    images = [pattern_image(i) for i in range(frames)]
    name = "sensor_msgs/msg/CompressedImage" if kind == "compressed" else "sensor_msgs/msg/Image"
    buf = io.BytesIO()
    writer = Ros2Writer(buf)
    schema = writer.register_msgdef(name, ROS_COMPRESSED if kind == "compressed" else ROS_IMAGE)
    for i, img in enumerate(images):
        t = EPOCH_NS + i * 50_000_000
        header = {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "camera"}
        if kind == "compressed":
            msg = {"header": header, "format": "png", "data": png(img)}
        else:
            h, w = img.shape[:2]
            msg = {"header": header, "height": h, "width": w, "encoding": "rgb8",
                   "is_bigendian": 0, "step": w * 3, "data": img[:, :, ::-1].tobytes()}  # fmt: skip
        writer.write_message("/camera", schema, msg, log_time=t, publish_time=t)
    writer.finish()
    if schema_text:
        path.write_bytes(buf.getvalue())
        return images
    buf.seek(0)
    copy = mcap_writer(path)
    channel = copy.register_channel("/camera", "cdr", copy.register_schema(name, "ros2msg", b""))
    for _, _, msg in make_reader(buf).iter_messages():
        copy.add_message(channel, log_time=msg.log_time, data=msg.data, publish_time=msg.log_time)
    copy.finish()
    return images


def full_mission(path: Path, frames: int = 4) -> None:
    """Every kind of message the recorder writes, for a few synthetic frames."""
    scene = small_scene(frames=frames)
    with MissionRecorder(path, {"scenario": "paper-multi", "seed": 3, "config": {"ants": 20}}) as r:
        for frame in scene:
            t = frame.timestamp
            r.write_frame(frame)
            boxes = {tt.target_id: tt.box for tt in frame.truth}
            r.write_annotations(t, boxes=boxes, points=[(5.0, 6.0)], polylines=[[(0, 0), (9, 9)]])
            r.write_scene(
                t,
                drone=(1.0, 2.0, 30.0),
                targets={tt.target_id: tt.position_m for tt in frame.truth},
                path=[(0.0, 0.0), (10.0, 5.0), (0.0, 0.0)],
            )
            lat, lon, _ = LocalFrame(frame.georef.home).to_geodetic(100.0, 50.0)
            r.write_location(t, "target-1", lat, lon)
            r.write_telemetry(
                Telemetry(time=t, position=(1.0, 2.0), altitude=30.0, lat_deg=47.4, lon_deg=8.5)
            )
            r.write_json("plan", t, {"order": [0, 2, 1, 0], "length_m": 12.5})
            r.write_json("events", t, {"kind": "replan", "message": "target 2 moved"})


def wait_for_recorded_seconds(path: Path, seconds: float, timeout: float) -> float:
    """Poll the growing file until it holds `seconds` of messages; return how many it held."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with path.open("rb") as f:
                times = [m.log_time for _, _, m in make_reader(f).iter_messages()]
        except Exception:  # caught mid-write (or not created yet): look again
            times = []
        if times and (max(times) - min(times)) / 1e9 >= seconds:
            return (max(times) - min(times)) / 1e9
        time.sleep(0.2)
    raise AssertionError(f"{path} never held {seconds} s of messages")
