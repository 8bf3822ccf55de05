"""The live Foxglove view, through a real WebSocket client speaking `foxglove.sdk.v1`.

The client (the `websockets` package) connects to the server the replay starts, reads the
advertised channels, subscribes to the camera and its annotations, and decodes what arrives: the
JPEG frame and the protobuf ImageAnnotations, as Foxglove's own app would.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import struct
import threading
from collections.abc import Callable

import cv2
import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

from gcs.cli.options import parse_address
from gcs.live_view import LiveView
from gcs.replay_run import run_replay
from pipeline.engine_config import EngineConfig
from replay.mcap_channels import ANNOTATIONS_TOPIC, IMAGE_TOPIC
from replay.mcap_source import McapFrameSource
from replay.mcap_writer import MissionRecorder, record_frames, step_channels
from tests.video_fixtures import scene

websockets = pytest.importorskip("websockets")
SUBPROTOCOL = "foxglove.sdk.v1"


async def _subscribe_and_read(
    url: str,
    topics: list[str],
    ready: threading.Event,
    want: int,
    keep: Callable[[str, bytes], bool] = lambda topic, data: True,
):
    """Advertised channels -> subscribe to `topics` -> the first `want` messages of each (that
    `keep` takes)."""
    got: dict[str, list[bytes]] = {t: [] for t in topics}
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL]) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        channels: dict[str, dict] = {}
        while not set(topics) <= set(channels):
            msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        subs = [{"id": k, "channelId": channels[t]["id"]} for k, t in enumerate(topics)]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        ready.set()
        while any(len(v) < want for v in got.values()):
            msg = await asyncio.wait_for(ws.recv(), 20)
            if isinstance(msg, bytes) and msg[0] == 0x01:  # MessageData
                sub_id, _log_time = struct.unpack_from("<IQ", msg, 1)
                if keep(topics[sub_id], msg[13:]):
                    got[topics[sub_id]].append(msg[13:])
    return channels, got


def test_a_client_subscribes_and_decodes_an_image_and_annotations(tmp_path):
    s = scene(4.0)
    path = tmp_path / "rec.mcap"
    record_frames(s, path, {"scenario": s.spec.name})
    ready = threading.Event()
    with LiveView("127.0.0.1", 0) as live:
        for spec in step_channels():  # what the recorder declares when it starts
            live.declare(spec)
        result: dict = {}

        def client() -> None:
            result["out"] = asyncio.run(
                _subscribe_and_read(live.url, [IMAGE_TOPIC, ANNOTATIONS_TOPIC], ready, 2)
            )

        thread = threading.Thread(target=client, daemon=True)
        thread.start()
        assert ready.wait(20)
        run_replay(McapFrameSource(path), EngineConfig(), live=live, time_scale=4.0)
        thread.join(30)
    channels, got = result["out"]
    assert channels[IMAGE_TOPIC]["schemaName"] == "foxglove.CompressedImage"
    assert channels[IMAGE_TOPIC]["encoding"] == "protobuf"
    image = CompressedImage.FromString(got[IMAGE_TOPIC][0])
    pixels = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_COLOR)
    assert pixels.shape == (s.spec.height, s.spec.width, 3)
    annotations = ImageAnnotations.FromString(got[ANNOTATIONS_TOPIC][-1])
    assert len(annotations.points) >= 1  # the tracked boxes
    assert annotations.texts[0].text.isdigit()


def test_with_no_client_nothing_is_built(tmp_path):
    with LiveView("127.0.0.1", 0) as live:
        recorder = MissionRecorder(None, live=live)
        assert not recorder.active
        assert not recorder.wants(IMAGE_TOPIC)
        recorder.close()
    assert live.url.startswith("ws://127.0.0.1:")


def test_foxglove_addresses():
    assert parse_address("8765") == ("127.0.0.1", 8765)
    assert parse_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_address("[::1]:9000") == ("::1", 9000)
    with pytest.raises(argparse.ArgumentTypeError, match="expected \\[HOST:\\]PORT"):
        parse_address("localhost:http")
    with pytest.raises(argparse.ArgumentTypeError, match=r"0\.\.65535"):
        parse_address("70000")


def test_fly_and_replay_say_where_the_live_view_is(tmp_path, capsys):
    from gcs.cli import main

    argv = ["fly", "--scenario", "paper-multi", "--vehicle", "kinematic", "--observer", "truth"]
    main([*argv, "--max-time", "3", "--quiet", "--foxglove", "0"])
    err = capsys.readouterr().err
    assert "uavgcs: Foxglove live view at ws://127.0.0.1:" in err
    assert "open in Foxglove: https://app.foxglove.dev" in err
    path = tmp_path / "rec.mcap"
    record_frames(scene(0.5), path, {})
    argv = ["replay", str(path), "--no-progress", "--foxglove", "127.0.0.1:0"]
    assert main(argv) == 1  # half a second of video: the mission is not complete
    assert "Foxglove live view at ws://127.0.0.1:" in capsys.readouterr().err
