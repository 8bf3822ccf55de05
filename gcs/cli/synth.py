"""`uavgcs synth`: render a seeded synthetic scene with ground truth to files.

SIGINT, SIGTERM and SIGHUP stop it between frames, as `record-sequence`: the frames so far are
finished under the partial name (`run.partial.mcap`, a folder's `scene.partial/` with its truth and
scene description), `--out` is left as it was, and the exit code is 128 + the signal's number.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from gcs import __version__
from gcs.cli.progress import with_bar
from gcs.interrupt import exit_code, stop_requested
from pipeline.errors import ConfigError
from replay.output_files import check_outputs, move_into, partial_path, write_bytes
from replay.scenario import ScenarioSpec, load_scenario, scenario_names

if TYPE_CHECKING:
    from replay.synthetic import SyntheticScene

HELP = "render a synthetic scene with ground truth to files"


def add_scene_options(parser: argparse.ArgumentParser, default: str = "paper-multi") -> None:
    """Options that pick and reshape a scenario; shared by every command that renders one."""
    parser.add_argument("--scenario", default=default, help=f"one of {', '.join(scenario_names())}")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--targets", type=int, help="override the number of targets (0..50)")
    parser.add_argument("--frames", type=int, help="number of frames (default: the scenario's)")
    parser.add_argument("--width", type=int, help="frame width in pixels")
    parser.add_argument("--height", type=int, help="frame height in pixels")
    parser.add_argument("--fps", type=float, help="frames per second")


def scene_from_args(args: argparse.Namespace) -> SyntheticScene:
    """The scenario named by the options, with the overrides applied and validated."""
    from replay.synthetic import SyntheticScene

    spec: ScenarioSpec = load_scenario(args.scenario)
    changes = {k: getattr(args, k) for k in ("width", "height", "fps") if getattr(args, k)}
    if args.fps is not None and args.fps <= 0:
        raise ConfigError(f"fps must be positive, got {args.fps}")
    spec = spec.replace(**changes) if changes else spec
    if args.frames is not None:
        if args.frames <= 0:
            raise ConfigError(f"--frames must be positive, got {args.frames}")
        spec = spec.replace(duration_s=args.frames / spec.fps)
    if args.targets is not None:
        spec = spec.with_target_count(args.targets)
    return SyntheticScene(spec, seed=args.seed)


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("synth", help=HELP)
    add_scene_options(parser)
    parser.add_argument(
        "--out",
        type=Path,
        required=True,
        help="output folder (PNG frames, truth.csv, scene.json), or FILE.mcap for a recording",
    )
    parser.add_argument(
        "--preview", type=Path, help="also write the first frame with its ground truth drawn (PNG)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    recording = args.out.suffix == ".mcap"
    check_outputs(
        {"--out": args.out, "--preview": args.preview}, folders=() if recording else ["--out"]
    )
    import cv2

    from replay.frame_dir import write_frame_dir
    from replay.mcap_writer import MissionRecorder
    from replay.preview import draw_truth

    if args.preview and not cv2.haveImageWriter(str(args.preview)):
        raise ConfigError(f"--preview {args.preview}: not an image type OpenCV writes (use .png)")
    scene = scene_from_args(args)
    meta = {
        "software": f"uavgcs {__version__}",
        "scenario": dataclasses.asdict(scene.spec),
        "seed": scene.seed,
    }
    if args.preview and len(scene):
        ok, image = cv2.imencode(args.preview.suffix, draw_truth(scene.frame(0)))
        if not ok:
            raise ConfigError(f"cannot encode the preview image {args.preview}")
        write_bytes(args.preview, image.tobytes())
    with stop_requested("uavgcs synth") as stop:
        frames = stop.steps(with_bar(scene, len(scene), "synth: frames"))
        if recording:
            recorder = MissionRecorder(args.out, meta)
            n = 0
            with recorder:
                for frame in frames:
                    recorder.write_frame(frame)
                    n += 1
                recorder.close(complete=not stop.requested)
            partial = recorder.partial
        else:
            partial = partial_path(args.out.resolve())  # `--out .` has no name of its own
            n = write_frame_dir(frames, partial, meta)
            if not stop.requested:
                move_into(partial, args.out)
    if stop.requested:
        print(
            f"synth: {stop.reason}: stopped after {n} frames; they are in {partial} "
            f"({args.out} is left as it was)"
        )
        return exit_code(stop)
    spec = scene.spec
    print(
        f"synth: {spec.name} seed {scene.seed}: {n} frames {spec.width}x{spec.height} "
        f"@ {spec.fps:g} fps, {spec.target_count} targets -> {args.out}"
    )
    return 0
