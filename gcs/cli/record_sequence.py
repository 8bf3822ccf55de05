"""`uavgcs record-sequence DIR --out FILE.mcap`: an OTB/UAV123 image sequence as a recording.

Real footage then replays like any flight: the frames (JPEG files stored as they are, others
encoded), the ground-truth box as target 0, and a georeference only when the operator gives a
scale, so a replay of an unscaled sequence says it is assuming one. SIGINT, SIGTERM and SIGHUP
stop it between frames: the frames so far are finished as a valid recording under the partial
name (`--out` is left as it was), and the exit code is 128 + the signal's number.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.cli.progress import with_bar
from gcs.interrupt import exit_code, stop_requested
from pipeline.errors import ConfigError, GcsError
from replay.output_files import check_outputs

if TYPE_CHECKING:
    from pipeline.camera import GeorefOptions
    from pipeline.types import HomePoint

HELP = "turn an OTB/UAV123 image sequence into an MCAP recording"


def add_georef_options(parser: argparse.ArgumentParser) -> None:
    """Scale and home of a camera whose recording has no georeference of its own."""
    parser.add_argument(
        "--metres-per-pixel",
        type=float,
        metavar="M",
        help="ground size of a pixel (overhead camera)",
    )
    parser.add_argument("--home-lat", type=float, metavar="DEG", help="home latitude, degrees")
    parser.add_argument("--home-lon", type=float, metavar="DEG", help="home longitude, degrees")


def home_from_args(args: argparse.Namespace) -> HomePoint | None:
    from pipeline.types import HomePoint

    if args.home_lat is None and args.home_lon is None:
        return None
    if args.home_lat is None or args.home_lon is None:
        raise ConfigError("give both --home-lat and --home-lon, or neither")
    if not (-90 <= args.home_lat <= 90 and -180 <= args.home_lon <= 180):
        raise ConfigError(f"home {args.home_lat}, {args.home_lon} is not a latitude/longitude")
    return HomePoint(args.home_lat, args.home_lon, HomePoint().alt_m)


def add_video_option(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--video",
        choices=("h264", "h265"),
        help=f"store {what} as foxglove.CompressedVideo in this codec instead of one JPEG each "
        "(much smaller; Foxglove plays it)",
    )


def georef_from_args(args: argparse.Namespace, altitude: float) -> GeorefOptions:
    """A video's georeference: --metres-per-pixel, else the [camera] table of --config."""
    from pipeline.camera import CameraConfig, GeorefOptions

    return GeorefOptions(
        metres_per_pixel=args.metres_per_pixel,
        camera=CameraConfig.from_toml(getattr(args, "config", None)),
        altitude=altitude,
        home=home_from_args(args),
    )


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("record-sequence", help=HELP)
    parser.add_argument(
        "folder", type=Path, help="sequence folder: img/*.jpg, groundtruth_rect.txt"
    )
    parser.add_argument("--out", type=Path, required=True, help="the .mcap file to write")
    parser.add_argument("--fps", type=float, default=30.0, help="frame rate to stamp (default 30)")
    parser.add_argument(
        "--max-frames", type=int, metavar="N", help="record only the first N frames"
    )
    add_georef_options(parser)
    add_video_option(parser, "the frames")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_outputs({"--out": args.out}, [args.folder])
    from pipeline.types import Georeference
    from replay.mcap_writer import MissionRecorder
    from replay.sequence import load_sequence

    if not (math.isfinite(args.fps) and args.fps > 0):
        raise ConfigError(f"--fps must be positive, got {args.fps}")
    if args.max_frames is not None and args.max_frames <= 0:
        raise ConfigError(f"--max-frames must be positive, got {args.max_frames}")
    mpp = args.metres_per_pixel
    if mpp is not None and not (math.isfinite(mpp) and mpp > 0):
        raise ConfigError(f"--metres-per-pixel must be positive, got {mpp}")
    seq = load_sequence(args.folder)
    first = seq.read(0)
    h, w = first.shape[:2]
    georef = Georeference.overhead(mpp or 1.0, (w / 2.0, h / 2.0), home_from_args(args))
    limit = min(len(seq), args.max_frames or len(seq))
    meta = {"source": "image sequence", "sequence": seq.name, "fps": args.fps, "frames": limit}
    if mpp is not None:
        meta["metres_per_pixel"] = mpp
    count = 0
    with stop_requested("uavgcs record-sequence") as stop:
        recorder = MissionRecorder(args.out, meta, video=args.video)
        try:
            with recorder:
                frames = with_bar(seq.frames(args.fps, georef), limit, "record-sequence: frames")
                for frame in stop.steps(frames):
                    if frame.index >= limit:
                        break
                    path = seq.paths[frame.index]
                    as_is = args.video is None and path.suffix.lower() in (".jpg", ".jpeg")
                    jpeg = path.read_bytes() if as_is else None
                    recorder.write_frame(frame, jpeg=jpeg, georef=mpp is not None)
                    count += 1
                recorder.close(complete=not stop.requested)
        except GcsError as exc:  # the recorder kept what it had under its partial name
            raise GcsError(
                f"{exc} (the {count} frames before it are in {recorder.partial}; "
                f"{args.out} is left as it was)"
            ) from exc
    if stop.requested:
        print(
            f"record-sequence: {stop.reason}: stopped after {count} frames; they are in "
            f"{recorder.partial} ({args.out} is left as it was)"
        )
        return exit_code(stop)
    truth = "with ground truth" if seq.truth else "without ground truth"
    stored = f" as {args.video} video" if args.video else ""
    print(
        f"record-sequence: {seq.name}: {count} frames {w}x{h} @ {args.fps:g} fps {truth}"
        f"{stored} -> {args.out}"
    )
    return 0
