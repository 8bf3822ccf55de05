"""Record a mission to MCAP that Foxglove shows without setup.

Camera frames go out as `foxglove.CompressedImage` (JPEG), or as `foxglove.CompressedVideo`
(H.264/H.265 access units, `video=`: far smaller files, and Foxglove plays them), overlays as
`foxglove.ImageAnnotations` stamped with their frame's time (so the Image panel pairs them),
positions as
`foxglove.LocationFix` (Map panel) and `foxglove.SceneUpdate` + `foxglove.FrameTransform` in a local
east-north-up frame (3D panel). Protobuf schemas come from foxglove-schemas-protobuf, registered
as FileDescriptorSets by mcap-protobuf-support. Plan, events, telemetry, ground truth and
georeference are JSON with JSON schemas (`replay.mcap_channels`), and a metadata record keeps the
software version with the caller's configuration, scenario and seed. Chunks are zstd-compressed and
CRC'd; everything is indexed, so readers seek by time.

A recording survives its process being killed: it is written to `run.partial.mcap` beside
`run.mcap` and renamed only when finished. Chunks are closed every `flush_s` seconds of recording
time (and at 1 MiB), and each closed chunk is followed by a footer with no summary and the closing
magic, which the next chunk overwrites. Between writes the partial file is therefore a valid MCAP
without an index, which `mcap`'s `make_reader` and `@mcap/core` read front to back up to the last
closed chunk. Chunk boundaries follow the recording's clock, not the wall clock, so the same input
still gives the same bytes. A write that fails (a full disk) cuts the file back to its last seal
and seals it again: the partial file stays the valid recording it was before the failure.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np
from foxglove_schemas_protobuf.CircleAnnotation_pb2 import CircleAnnotation
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.LocationFix_pb2 import LocationFix
from foxglove_schemas_protobuf.Point2_pb2 import Point2
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.PointsAnnotation_pb2 import PointsAnnotation
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneEntityDeletion_pb2 import SceneEntityDeletion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.TextAnnotation_pb2 import TextAnnotation
from foxglove_schemas_protobuf.TextPrimitive_pb2 import TextPrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.message import Message as ProtoMessage
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.data_stream import RecordBuilder
from mcap.records import Footer
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

from pipeline.errors import ConfigError, GcsError
from pipeline.types import Box, Frame, Georeference, Telemetry
from replay.mcap_channels import (
    ANNOTATIONS_TOPIC,
    CAMERA_FRAME_ID,
    DRONE_FRAME_ID,
    GEOREF_TOPIC,
    IMAGE_TOPIC,
    LOCAL_FRAME_ID,
    LOCATION_PREFIX,
    METADATA_NAME,
    SCENE_TOPIC,
    STEP_JSON_TOPICS,
    TF_TOPIC,
    TRUTH_TOPIC,
    ChannelSink,
    ChannelSpec,
    encode_json,
    georef_to_json,
    json_spec,
    project_topic,
    proto_spec,
    truth_to_json,
)
from replay.output_files import partial_path
from replay.palette import target_colour_unit
from replay.video_encode import AccessUnit, AccessUnitEncoder

Point = tuple[float, float]


def software_version() -> str:
    try:
        return version("uavgcs")
    except PackageNotFoundError:  # a source tree that was never installed
        return "0.0.0+unknown"


def track_color(track_id: int, alpha: float = 1.0) -> Color:
    """The target's colour in the console and the plots (`replay.palette`), for Foxglove."""
    r, g, b = target_colour_unit(track_id)
    return Color(r=r, g=g, b=b, a=alpha)


def _seal() -> bytes:
    """A footer saying "no summary" (summary_start 0) and the closing magic: what makes a file
    cut after its last closed chunk a complete, unindexed MCAP."""
    builder = RecordBuilder()
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
    return builder.end() + MCAP0_MAGIC


_SEAL = _seal()


def step_channels(video: str | None = None) -> list[ChannelSpec]:
    """The channels a mission step is recorded on (`replay.mcap_steps`): a live view advertises
    them all at once, so a client can subscribe before the first message of each."""
    camera = CompressedVideo if video is not None else CompressedImage
    protos = {
        IMAGE_TOPIC: camera,
        ANNOTATIONS_TOPIC: ImageAnnotations,
        SCENE_TOPIC: SceneUpdate,
        TF_TOPIC: FrameTransform,
        LOCATION_PREFIX + "drone": LocationFix,
    }
    jsons = [GEOREF_TOPIC, TRUTH_TOPIC, *map(project_topic, STEP_JSON_TOPICS)]
    return [proto_spec(t, cls) for t, cls in protos.items()] + [json_spec(t) for t in jsons]


class McapFile:
    """One MCAP file being written: start -> channels registered from their specs -> messages ->
    finish. It streams into `partial` (see the module docstring) and becomes `path` when closed
    cleanly; when closed after a failure it is finished (index and footer written) but keeps its
    partial name, so a run that failed half-way leaves a valid recording of what happened before
    without replacing an earlier, complete `path`."""

    def __init__(
        self,
        path: str | Path,
        metadata: Mapping[str, str],
        *,
        chunk_size: int = 1 << 20,
        flush_s: float = 1.0,
    ) -> None:
        if not (math.isfinite(flush_s) and flush_s > 0):
            raise ConfigError(f"flush_s must be a positive number of seconds, got {flush_s}")
        self.path = Path(path)
        self.partial = partial_path(self.path)
        try:
            self._file = self.partial.open("wb")
        except OSError as exc:
            raise GcsError(f"cannot write {self.partial}: {exc.strerror}") from exc
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"uavgcs/{software_version()}")
        self._flush_ns = round(flush_s * 1e9)
        self._chunk_due_ns: int | None = None  # log time at which the open chunk is closed
        self._sealed_at = -1  # file offset of the last seal
        self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, schema name)
        self._schema_ids: dict[str, int] = {}
        self.failed: str | None = None  # why writing stopped (then the file holds what it had)
        with self._failing("write"):
            self._writer.add_metadata(METADATA_NAME, dict(metadata))
            self._seal()

    def finish(self, *, complete: bool = True) -> None:
        if self.failed is not None:
            return  # cut back and sealed when it failed: nothing more to write
        with self._failing("finish"):
            self._writer.finish()
            self._file.truncate()  # the finished file ends where its footer does
            self._file.close()
        try:
            if complete:
                self.partial.replace(self.path)
        except OSError as exc:
            raise GcsError(f"cannot rename {self.partial} to {self.path}: {exc.strerror}") from exc

    @contextlib.contextmanager
    def _failing(self, what: str) -> Iterator[None]:
        """An OS error inside (a full disk, an I/O error) leaves the file as it was at its last
        seal (`_abandon`) and becomes one `GcsError` saying so; later writes are refused."""
        if self.failed is not None:
            raise GcsError(f"the recording {self.partial} stopped earlier: {self.failed}")
        try:
            yield
        except OSError as exc:
            self.failed = exc.strerror or str(exc)
            kept = self._abandon()
            raise GcsError(
                f"cannot {what} the recording {self.partial}: {self.failed} ({kept})"
            ) from exc

    def _abandon(self) -> str:
        """Cut the file back to where its last seal began and write the seal again (the space of
        the failed chunk is free again), under the buffered writer, whose unwritten bytes must
        never land: closing the raw file first makes its close and flush do nothing."""
        raw, fd = self._file.raw, self._file.fileno()
        end = max(self._sealed_at, 0)
        try:
            os.ftruncate(fd, end)
            os.pwrite(fd, _SEAL, end)
            kept = "it keeps what was recorded before, readable"
        except OSError:
            kept = "what was recorded before may be cut short"
        finally:
            raw.close()
        return kept

    def _seal(self) -> None:
        """Write what the file still needs to be complete (see `_SEAL`) after everything written
        so far, and seek back over it: the next write replaces it."""
        end = self._file.tell()
        if end == self._sealed_at:
            return
        self._file.write(_SEAL)
        self._file.flush()
        self._file.seek(end)
        self._sealed_at = end

    def _channel(self, spec: ChannelSpec) -> int:
        known = self._channels.get(spec.topic)
        if known is not None:
            if known[1] != spec.schema_name:
                raise ConfigError(f"topic {spec.topic} carries {known[1]}, not {spec.schema_name}")
            return known[0]
        schema_id = self._schema_ids.get(spec.schema_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                spec.schema_name, spec.schema_encoding, spec.schema_data
            )
            self._schema_ids[spec.schema_name] = schema_id
        channel_id = self._writer.register_channel(spec.topic, spec.message_encoding, schema_id)
        self._channels[spec.topic] = (channel_id, spec.schema_name)
        return channel_id

    def write(self, spec: ChannelSpec, ns: int, data: bytes) -> None:
        with self._failing("write"):
            channel_id = self._channel(spec)
            if self._chunk_due_ns is None:
                self._chunk_due_ns = ns + self._flush_ns
            elif ns >= self._chunk_due_ns:
                self._writer.flush()  # closes the chunk: a kill now loses at most `flush_s`
                self._chunk_due_ns = ns + self._flush_ns
            self._writer.add_message(channel_id, log_time=ns, data=data, publish_time=ns)
            if self._file.tell() != self._sealed_at:  # a chunk was written (by time or size)
                self._seal()


class MissionRecorder:
    """A context manager that records a mission; times `t` are seconds from `start_ns`.

    Messages go to an MCAP file at `path` (an `McapFile`), to a `live` sink (the Foxglove live
    view), or both, each channel declared from the same `ChannelSpec`. With only a live sink,
    messages nobody is subscribed to are not even built (`active`, `wants`).
    """

    def __init__(
        self,
        path: str | Path | None,
        metadata: Mapping[str, Any] | None = None,
        *,
        start_ns: int = 0,
        jpeg_quality: int = 80,
        chunk_size: int = 1 << 20,
        flush_s: float = 1.0,
        video: str | None = None,
        live: ChannelSink | None = None,
    ) -> None:
        if not 1 <= jpeg_quality <= 100:
            raise ConfigError(f"JPEG quality must be 1..100, got {jpeg_quality}")
        if path is None and live is None:
            raise ConfigError("a recorder needs a file, a live sink or both")
        self._start_ns = int(start_ns)
        self._jpeg = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
        # `video`: frames as H.264/H.265 access units (foxglove.CompressedVideo), not JPEGs
        self._video = AccessUnitEncoder(video) if video is not None else None
        self._live = live
        self._last_georef: np.ndarray | None = None
        self._closed = False
        record = {"version": software_version(), "time_origin_ns": str(self._start_ns)}
        for key, value in (metadata or {}).items():
            record[str(key)] = value if isinstance(value, str) else encode_json(value).decode()
        self._file = (
            None if path is None else McapFile(path, record, chunk_size=chunk_size, flush_s=flush_s)
        )
        if live is not None:
            for spec in step_channels(video):
                live.declare(spec)  # advertised at once, so a client can subscribe to it

    @property
    def path(self) -> Path | None:
        return self._file.path if self._file is not None else None

    @property
    def partial(self) -> Path | None:
        return self._file.partial if self._file is not None else None

    @property
    def failed(self) -> str | None:
        """Why the file stopped taking messages (a full disk), or None."""
        return self._file.failed if self._file is not None else None

    @property
    def active(self) -> bool:
        """Whether anything takes messages now: a file always, a live view once subscribed."""
        return self._file is not None or self._live.active  # type: ignore[union-attr]

    def wants(self, topic: str) -> bool:
        return self._file is not None or self._live.wants(topic)  # type: ignore[union-attr]

    def __enter__(self) -> MissionRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close(complete=exc_type is None)

    def close(self, *, complete: bool = True) -> None:
        """Finish the file (index, summary, footer); `complete` names it `path`, else it stays
        `partial`. Closing twice does nothing; the live sink is its owner's to close."""
        if self._closed:
            return
        if self._video is not None and self.failed is None:  # the frames the encoder holds
            for unit in self._video.flush():
                self._write_unit(unit)
        self._closed = True
        if self._file is not None:
            self._file.finish(complete=complete)

    # -- camera -------------------------------------------------------------------------------

    def write_frame(self, frame: Frame, *, jpeg: bytes | None = None, georef: bool = True) -> None:
        """The image (or `jpeg`, its already-encoded bytes, stored as is), its ground truth when
        known, and its georeference when it changed, unless `georef` is False (a camera whose
        scale nobody knows: the replay then asks for one), all at the frame's timestamp."""
        t = frame.timestamp
        if georef:
            self._write_georef(t, frame.georef)
        if frame.truth is not None:
            self.write_json(TRUTH_TOPIC, t, truth_to_json(frame.truth))
        if not self.wants(IMAGE_TOPIC):
            return
        if self._video is not None:
            for unit in self._video.encode(frame):
                self._write_unit(unit)
            return
        if jpeg is None:
            ok, buf = cv2.imencode(".jpg", frame.image, self._jpeg)
            if not ok:
                raise GcsError(f"frame {frame.index} does not encode as JPEG")
            jpeg = buf.tobytes()
        msg = CompressedImage(
            timestamp=self._stamp(t), frame_id=CAMERA_FRAME_ID, data=jpeg, format="jpeg"
        )
        self._write_proto(IMAGE_TOPIC, t, msg)

    def _write_unit(self, unit: AccessUnit) -> None:
        """One access unit as foxglove.CompressedVideo, at the time of the frame it encodes."""
        assert self._video is not None
        t = unit.timestamp
        msg = CompressedVideo(
            timestamp=self._stamp(t), frame_id=CAMERA_FRAME_ID, data=unit.data,
            format=self._video.format,
        )  # fmt: skip
        self._write_proto(IMAGE_TOPIC, t, msg)

    def _write_georef(self, t: float, georef: Georeference) -> None:
        H = georef.pixel_to_ground
        if self._last_georef is not None and np.array_equal(H, self._last_georef):
            return
        self._last_georef = H.copy()
        self.write_json(GEOREF_TOPIC, t, georef_to_json(georef))

    def write_annotations(
        self,
        t: float,
        *,
        boxes: Mapping[int, Box] | Iterable[tuple[int, Box]] = (),
        points: Sequence[Point] = (),
        polylines: Sequence[Sequence[Point]] = (),
    ) -> None:
        """Overlays for the frame at `t`: track boxes with their ids, predicted points (small
        circles) and polylines (e.g. the plan drawn in the image), all in pixels."""
        if not self.wants(ANNOTATIONS_TOPIC):
            return
        items = boxes.items() if isinstance(boxes, Mapping) else boxes
        msg = ImageAnnotations()
        stamp = self._stamp(t)
        for track_id, box in items:
            color = track_color(track_id)
            corners = ((box.x, box.y), (box.x + box.w, box.y), (box.x + box.w, box.y + box.h))
            msg.points.append(
                PointsAnnotation(
                    timestamp=stamp,
                    type=PointsAnnotation.LINE_LOOP,
                    points=[Point2(x=x, y=y) for x, y in (*corners, (box.x, box.y + box.h))],
                    outline_color=color,
                    thickness=2.0,
                )
            )
            msg.texts.append(
                TextAnnotation(
                    timestamp=stamp,
                    position=Point2(x=box.x, y=max(0.0, box.y - 4.0)),
                    text=str(track_id),
                    font_size=14.0,
                    text_color=color,
                    background_color=Color(r=0.0, g=0.0, b=0.0, a=0.6),
                )
            )
        for x, y in points:
            msg.circles.append(
                CircleAnnotation(
                    timestamp=stamp,
                    position=Point2(x=x, y=y),
                    diameter=8.0,
                    thickness=2.0,
                    outline_color=Color(r=1.0, g=1.0, b=0.0, a=1.0),
                )
            )
        for line in polylines:
            msg.points.append(
                PointsAnnotation(
                    timestamp=stamp,
                    type=PointsAnnotation.LINE_STRIP,
                    points=[Point2(x=x, y=y) for x, y in line],
                    outline_color=Color(r=0.2, g=1.0, b=0.4, a=1.0),
                    thickness=2.0,
                )
            )
        msg.timestamp.CopyFrom(stamp)
        self._write_proto(ANNOTATIONS_TOPIC, t, msg)

    # -- map and 3D ---------------------------------------------------------------------------

    def write_location(self, t: float, name: str, lat: float, lon: float, alt: float = 0.0) -> None:
        """One entity (the drone, a target) on the Map panel, topic `/map/<name>`."""
        if not self.wants(LOCATION_PREFIX + name):
            return
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise ConfigError(f"location of {name} is not finite: {lat}, {lon}")
        msg = LocationFix(
            timestamp=self._stamp(t),
            frame_id=name,
            latitude=lat,
            longitude=lon,
            altitude=alt,
            position_covariance_type=LocationFix.UNKNOWN,
        )
        self._write_proto(LOCATION_PREFIX + name, t, msg)

    def write_scene(
        self,
        t: float,
        *,
        drone: tuple[float, float, float] | None = None,
        targets: Mapping[int, Point] | None = None,
        path: Sequence[Point] = (),
    ) -> None:
        """The whole local scene at `t` (it replaces the previous one): the drone at (east,
        north, altitude), targets on the ground, and the planned path; plus the local -> drone
        transform, so the 3D panel can follow the drone."""
        if not (self.wants(SCENE_TOPIC) or self.wants(TF_TOPIC)):
            return
        stamp = self._stamp(t)
        update = SceneUpdate(
            deletions=[SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletion.ALL)]
        )
        if drone is not None:
            e, n, alt = drone
            update.entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=LOCAL_FRAME_ID,
                    id="drone",
                    spheres=[
                        SpherePrimitive(
                            pose=_pose(e, n, alt),
                            size=Vector3(x=3.0, y=3.0, z=1.0),
                            color=Color(r=1.0, g=1.0, b=1.0, a=1.0),
                        )
                    ],
                )
            )
            tf = FrameTransform(
                timestamp=stamp,
                parent_frame_id=LOCAL_FRAME_ID,
                child_frame_id=DRONE_FRAME_ID,
                translation=Vector3(x=e, y=n, z=alt),
                rotation=Quaternion(w=1.0),
            )
            self._write_proto(TF_TOPIC, t, tf)
        for target_id, (e, n) in (targets or {}).items():
            update.entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=LOCAL_FRAME_ID,
                    id=f"target/{target_id}",
                    cylinders=[
                        CylinderPrimitive(
                            pose=_pose(e, n, 0.5),
                            size=Vector3(x=2.0, y=2.0, z=1.0),
                            bottom_scale=1.0,
                            top_scale=1.0,
                            color=track_color(target_id),
                        )
                    ],
                    texts=[
                        TextPrimitive(
                            pose=_pose(e, n, 2.0),
                            billboard=True,
                            font_size=14.0,
                            scale_invariant=True,
                            color=track_color(target_id),
                            text=str(target_id),
                        )
                    ],
                )
            )
        if len(path) >= 2:
            update.entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id=LOCAL_FRAME_ID,
                    id="plan",
                    lines=[
                        LinePrimitive(
                            type=LinePrimitive.LINE_STRIP,
                            pose=_pose(0.0, 0.0, 0.0),
                            thickness=3.0,
                            scale_invariant=True,
                            points=[Point3(x=e, y=n, z=0.2) for e, n in path],
                            color=Color(r=0.2, g=1.0, b=0.4, a=1.0),
                        )
                    ],
                )
            )
        self._write_proto(SCENE_TOPIC, t, update)

    # -- JSON channels ------------------------------------------------------------------------

    def write_json(self, topic: str, t: float, obj: Any) -> None:
        """A JSON message; `plan`, `events`, `telemetry` (or any name) go under `/uavgcs/`."""
        spec = json_spec(project_topic(topic))
        if self.wants(spec.topic):
            self._add(spec, t, encode_json(obj))

    def write_telemetry(self, telemetry: Telemetry) -> None:
        """The vehicle's report as JSON, and the drone on the map when it has a GPS position."""
        self.write_json("telemetry", telemetry.time, telemetry)
        if math.isfinite(telemetry.lat_deg) and math.isfinite(telemetry.lon_deg):
            self.write_location(
                telemetry.time, "drone", telemetry.lat_deg, telemetry.lon_deg, telemetry.altitude
            )

    # -- plumbing -----------------------------------------------------------------------------

    def _log_time(self, t: float) -> int:
        ns = self._start_ns + round(t * 1e9) if math.isfinite(t) else -1
        if ns < 0:
            raise ConfigError(f"recording time {t} s is before the recording's start")
        return ns

    def _stamp(self, t: float) -> Timestamp:
        ns = self._log_time(t)
        return Timestamp(seconds=ns // 1_000_000_000, nanos=ns % 1_000_000_000)

    def _write_proto(self, topic: str, t: float, msg: ProtoMessage) -> None:
        self._add(proto_spec(topic, msg.__class__), t, msg.SerializeToString())

    def _add(self, spec: ChannelSpec, t: float, data: bytes) -> None:
        if self._closed:
            raise GcsError(f"{self.path} is already closed")
        ns = self._log_time(t)
        if self._file is not None:
            self._file.write(spec, ns, data)
        if self._live is not None:
            self._live.write(spec, ns, data)


def _pose(x: float, y: float, z: float) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(w=1.0))


def record_frames(
    frames: Iterable[Frame],
    path: str | Path,
    metadata: Mapping[str, Any],
    *,
    video: str | None = None,
) -> int:
    """Write a frame source (frames, truth, georeference) as a recording; returns the count.
    `video` ("h264", "h265") stores the frames as video instead of one JPEG each."""
    count = 0
    with MissionRecorder(path, metadata, video=video) as recorder:
        for frame in frames:
            recorder.write_frame(frame)
            count += 1
    return count
