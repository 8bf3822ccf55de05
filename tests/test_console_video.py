"""The console on a video file (an MP4 PyAV writes in the test) with its live Foxglove view.

Driven through Textual's Pilot as an operator would: the session is built from `console`'s own
command line (`--source flight.mp4 --foxglove 127.0.0.1:0`), a target is marked with the
keyboard on the first frame, the video plays and seeks, while a real WebSocket client
(`foxglove.sdk.v1`) subscribed to the camera and its annotations decodes what the console
streams.
"""

from __future__ import annotations

import asyncio
import threading

import cv2
import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

from gcs.cli import build_parser
from gcs.cli.console import console_app, live_session, start
from replay.mcap_channels import ANNOTATIONS_TOPIC, IMAGE_TOPIC
from tests.test_console_app import SIZE, Notes, mark_with_keyboard, wait_for
from tests.test_live_view import _subscribe_and_read
from tests.video_fixtures import scene_video

pytest.importorskip("websockets")


def _boxed(topic: str, data: bytes) -> bool:
    """Camera frames, and annotations that draw at least one box."""
    return topic != ANNOTATIONS_TOPIC or len(ImageAnnotations.FromString(data).points) > 0


def test_the_console_plays_seeks_and_streams_a_video_file_live(tmp_path):
    video = tmp_path / "flight.mp4"
    # Long enough that the +5 s seek never meets the end, however far the video has played
    # (at 7 s a loaded machine let it pass 2.5 s before the seek, which then stopped at the end).
    shown = scene_video(video, seconds=12.0)
    target = next(t.box for t in shown.frame(0).truth or () if t.in_frame)
    argv = ["console", "--source", str(video), "--metres-per-pixel", "0.25", "--paused",
            "--foxglove", "127.0.0.1:0", "--graphics", "cells"]  # fmt: skip
    args = build_parser(argv).parse_args(argv)
    started = start(args)
    result: dict = {}
    with live_session(args, started) as live:
        assert live is not None
        ready = threading.Event()
        topics = [IMAGE_TOPIC, ANNOTATIONS_TOPIC]

        def client() -> None:
            result["out"] = asyncio.run(_subscribe_and_read(live.url, topics, ready, 2, _boxed))

        reader = threading.Thread(target=client, daemon=True)
        reader.start()
        assert ready.wait(20), "the client did not subscribe"
        app = console_app(args, started)
        notes = Notes()
        app.notify = notes  # type: ignore[method-assign]

        async def drive() -> None:
            async with app.run_test(size=SIZE) as pilot:
                await wait_for(pilot, lambda: app.view is not None, 20, "the first frame")
                assert app.view.source.startswith("flight.mp4 [video stream 0 (h264 640x480)")
                assert app.view.duration_s == pytest.approx(12.0, abs=0.05)
                await mark_with_keyboard(pilot, app, target)
                await wait_for(pilot, lambda: app.view.snapshot.targets, 10, "the marked target")
                await pilot.press("space")
                await wait_for(pilot, lambda: app.view.video_s > 0.5, 20, "the video to play")
                before = app.view.video_s
                await pilot.press("right_square_bracket")  # +5 s
                await wait_for(pilot, lambda: app.view.video_s > before + 4.5, 20, "the seek")
                await wait_for(pilot, lambda: not reader.is_alive(), 30, "the live client")

        asyncio.run(drive())
    assert any(n.startswith("Foxglove live view at ws://127.0.0.1:") for n in notes)
    channels, got = result["out"]
    assert channels[IMAGE_TOPIC]["schemaName"] == "foxglove.CompressedImage"
    image = CompressedImage.FromString(got[IMAGE_TOPIC][-1])
    pixels = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_COLOR)
    assert pixels.shape == (480, 640, 3)
    annotations = ImageAnnotations.FromString(got[ANNOTATIONS_TOPIC][-1])
    assert annotations.texts[0].text == "1"  # the marked target, by its id
