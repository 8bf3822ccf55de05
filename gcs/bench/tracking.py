"""`uavgcs bench tracking`: the project's KCF against OpenCV's KCF and CSRT, OTB protocol.

Each tracker starts on frame 1 from the ground-truth box and tracks the rest. Scores, over the
frames after the first that have ground truth: precision = share of frames with a centre error
of at most 20 px; success AUC = mean over 21 IoU thresholds 0, 0.05, ..., 1 of the share of frames
whose IoU exceeds the threshold (OTB's curve). Updates per second count `update()` calls only:
each tracker runs alone over a sequence, every frame decoded (or rendered) before the update that
gets it. OpenCV's trackers come from opencv-contrib-python-headless, a benchmark peer that is
never a runtime dependency.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from gcs.bench.report import print_table, write_json
from pipeline.errors import SourceError
from pipeline.kcf import KCFTracker
from pipeline.tracking import MultiTargetTracker
from pipeline.types import Box
from replay.sequence import find_sequences

DEFAULT_SEQUENCES = Path("../shared/data/tracking/uav123_10fps")
PRECISION_PX = 20.0
IOU_THRESHOLDS = np.linspace(0.0, 1.0, 21)
OURS = "uavgcs KCF"


class Tracker(Protocol):
    def init(self, image: np.ndarray, box: tuple[float, float, float, float]) -> object: ...
    def update(self, image: np.ndarray) -> tuple[bool, Sequence[float]]: ...


@dataclass(frozen=True)
class Score:
    precision: float  # share of frames with centre error <= 20 px
    success_auc: float  # area under the success curve (21 IoU thresholds)
    updates_per_s: float  # wall clock
    cpu_ms_per_update: float  # process CPU time: less sensitive to other load on the machine
    frames: int  # frames scored


class Stopwatch:
    """Wall-clock and process CPU seconds spent inside `with watch:` blocks only."""

    def __init__(self) -> None:
        self.wall = 0.0
        self.cpu = 0.0

    def __enter__(self) -> Stopwatch:
        self._wall0, self._cpu0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall += time.perf_counter() - self._wall0
        self.cpu += time.process_time() - self._cpu0


class _OpenCVTracker:
    """An OpenCV tracker behind the common interface: integer boxes in, float boxes out."""

    def __init__(self, create: Callable[[], object]) -> None:
        self._tracker = create()
        self._box = (0.0, 0.0, 0.0, 0.0)

    def init(self, image: np.ndarray, box: tuple[float, float, float, float]) -> None:
        x, y, w, h = box
        self._box = box
        self._tracker.init(image, (round(x), round(y), max(round(w), 1), max(round(h), 1)))  # type: ignore[attr-defined]

    def update(self, image: np.ndarray) -> tuple[bool, Sequence[float]]:
        try:
            ok, box = self._tracker.update(image)  # type: ignore[attr-defined]
        except cv2.error:
            return False, self._box
        if ok:
            self._box = tuple(float(v) for v in box)
        return bool(ok), self._box


def opencv_peers() -> tuple[dict[str, Callable[[], Tracker]], str | None]:
    """OpenCV's KCF and CSRT when this cv2 has them, else a note saying why they are missing."""
    makers: dict[str, Callable[[], Tracker]] = {}
    for name, attr in (("OpenCV KCF", "TrackerKCF"), ("OpenCV CSRT", "TrackerCSRT")):
        create = getattr(cv2, f"{attr}_create", None) or getattr(
            getattr(cv2, attr, None), "create", None
        )
        if create is not None:
            makers[name] = lambda create=create: _OpenCVTracker(create)
    note = None
    if not makers:
        note = (
            f"OpenCV {cv2.__version__} here has no TrackerKCF/TrackerCSRT (they are in "
            "opencv-contrib-python-headless; run the bench from a venv that has it, e.g. "
            "/work/venv-bench): showing the project's tracker alone"
        )
    return makers, note


def accuracy(boxes: Sequence[Box], truth: Sequence[Box | None]) -> tuple[float, float, int]:
    """OTB precision@20 and success AUC of `boxes` against `truth` (None: frame not scored),
    and the number of frames scored."""
    errors, ious = [], []
    for box, gt in zip(boxes, truth, strict=True):
        if gt is None:
            continue
        (cx, cy), (gx, gy) = box.center, gt.center
        errors.append(float(np.hypot(cx - gx, cy - gy)))
        ious.append(box.iou(gt))
    if not errors:
        return float("nan"), float("nan"), 0
    err, iou = np.array(errors), np.array(ious)
    success = [(iou > t).mean() for t in IOU_THRESHOLDS]
    return float((err <= PRECISION_PX).mean()), float(np.mean(success)), len(errors)


def score(boxes: Sequence[Box], truth: Sequence[Box | None], watch: Stopwatch) -> Score:
    """Accuracy plus the update rate measured by `watch`."""
    precision, auc, frames = accuracy(boxes, truth)
    n = max(len(boxes), 1)
    rate = len(boxes) / watch.wall if watch.wall > 0 else float("inf")
    return Score(precision, auc, rate, 1e3 * watch.cpu / n, frames)


def run_each(
    makers: dict[str, Callable[[], Tracker]],
    frames: Callable[[], Iterable[np.ndarray]],
    truth: Sequence[Box | None],
) -> dict[str, Score]:
    """Each tracker alone over the frames (`frames()` yields them afresh); only `update()` is
    timed, and no other tracker's threads or caches run in between."""
    if truth[0] is None:
        raise SourceError("the first frame has no ground-truth box to start from")
    return {name: track_sequence(make(), frames(), truth) for name, make in makers.items()}


def track_sequence(
    tracker: Tracker, frames: Iterable[np.ndarray], truth: Sequence[Box | None]
) -> Score:
    """Init on the first frame from its truth, update on every other frame, score."""
    frame_iter = iter(frames)
    tracker.init(next(frame_iter), truth[0].as_tuple())  # type: ignore[union-attr]
    boxes: list[Box] = []
    watch = Stopwatch()
    for image in frame_iter:  # decoded before the clock starts
        with watch:
            _, box = tracker.update(image)
        boxes.append(Box(*(float(v) for v in box)))
    return score(boxes, truth[1 : len(boxes) + 1], watch)


def synthetic_sequences(
    scenarios: Sequence[str], frames: int, seed: int
) -> Iterable[tuple[str, list[np.ndarray], list[Box | None]]]:
    """(name, images, truth) per target of each scenario, rendered up front."""
    from replay.scenario import load_scenario
    from replay.synthetic import SyntheticScene

    for name in scenarios:
        scene = SyntheticScene(load_scenario(name), seed=seed)
        rendered = [scene.frame(i) for i in range(min(frames, len(scene)))]
        for k in range(scene.spec.target_count):
            truth = [_visible_truth(f.truth, k) for f in rendered]
            if truth[0] is not None:
                yield f"{name}#{k}", [f.image for f in rendered], truth


def _visible_truth(truth: Sequence | None, k: int) -> Box | None:
    if not truth:
        return None
    t = truth[k]
    return t.box if t.in_frame and t.occluded < 0.5 else None


def multi_target_row(
    peers: dict[str, Callable[[], Tracker]], targets: int, frames: int, seed: int
) -> dict[str, dict[str, float]]:
    """ms per frame for `targets` targets at 640x480: MultiTargetTracker vs separate OpenCV KCFs."""
    from replay.scenario import load_scenario
    from replay.synthetic import SyntheticScene

    spec = load_scenario("paper-multi").replace(width=640, height=480).with_target_count(targets)
    scene = SyntheticScene(spec, seed=seed)
    rendered = [scene.frame(i) for i in range(min(frames, len(scene)))]
    first = rendered[0]
    starts = [t.box for t in first.truth or ()]
    results: dict[str, dict[str, float]] = {}

    multi = MultiTargetTracker()
    ids = [multi.add(first.image, box) for box in starts]
    watch, hits, scored = Stopwatch(), 0, 0
    for f in rendered[1:]:
        with watch:
            tracks = {t.track_id: t for t in multi.update(f.image)}
        h, s = _hits([tracks[i].box for i in ids], f.truth)
        hits, scored = hits + h, scored + s
    results[f"{OURS} (MultiTargetTracker)"] = _multi_figures(watch, len(rendered) - 1, hits, scored)

    if "OpenCV KCF" in peers:
        cv_trackers = [peers["OpenCV KCF"]() for _ in starts]
        for tr, box in zip(cv_trackers, starts, strict=True):
            tr.init(first.image, box.as_tuple())
        watch, hits, scored = Stopwatch(), 0, 0
        for f in rendered[1:]:
            with watch:
                out = [tr.update(f.image)[1] for tr in cv_trackers]
            h, s = _hits([Box(*b) for b in out], f.truth)
            hits, scored = hits + h, scored + s
        results[f"OpenCV KCF x{targets}"] = _multi_figures(watch, len(rendered) - 1, hits, scored)
    return results


def _hits(boxes: Sequence[Box], truth: Sequence | None) -> tuple[int, int]:
    """Frames' targets within 20 px of the truth, and how many were scored."""
    hits = scored = 0
    for k, box in enumerate(boxes):
        gt = _visible_truth(truth, k)
        if gt is not None:
            scored += 1
            hits += np.hypot(box.center[0] - gt.center[0], box.center[1] - gt.center[1]) <= 20
    return hits, scored


def _multi_figures(watch: Stopwatch, frames: int, hits: int, scored: int) -> dict[str, float]:
    return {
        "ms_per_frame": 1e3 * watch.wall / frames,
        "cpu_ms_per_frame": 1e3 * watch.cpu / frames,
        "precision": hits / scored if scored else 0.0,
    }


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "tracking", help="tracker precision, success AUC and speed vs OpenCV KCF and CSRT"
    )
    parser.add_argument(
        "--sequences",
        type=Path,
        help=f"folder of OTB/UAV123 sequences (default {DEFAULT_SEQUENCES}, skipped if absent)",
    )
    parser.add_argument(
        "--scenario",
        action="append",
        dest="scenarios",
        help="synthetic scenario to score per target (repeatable; default paper-single, crossing)",
    )
    parser.add_argument("--frames", type=int, default=300, help="frames per synthetic scenario")
    parser.add_argument("--targets", type=int, default=10, help="targets of the multi-target row")
    parser.add_argument("--multi-frames", type=int, default=150, help="frames of that row")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    peers, note = opencv_peers()
    if note:
        print(note)
    makers: dict[str, Callable[[], Tracker]] = {OURS: KCFTracker, **peers}
    figures: dict[str, object] = {"sequences": {}, "multi_target": {}}

    rows_by_seq: dict[str, dict[str, Score]] = {}
    folder = args.sequences or DEFAULT_SEQUENCES
    if folder.is_dir():
        for seq in find_sequences(folder):
            if not seq.truth:
                print(f"note: {seq.name} has no ground truth, skipped")
                continue
            rows_by_seq[seq.name] = run_each(makers, seq.images, seq.truth)
    elif args.sequences:
        raise SourceError(f"sequence folder {folder} does not exist")
    else:
        print(f"note: no sequences at {folder} (pass --sequences DIR): real-video rows skipped")
    for name, images, truth in synthetic_sequences(
        args.scenarios or ["paper-single", "crossing"], args.frames, args.seed
    ):
        rows_by_seq[name] = run_each(makers, lambda images=images: iter(images), truth)

    rows: list[list[object]] = []
    for seq_name, scores in rows_by_seq.items():
        for n, sc in scores.items():
            figs = (sc.frames, sc.precision, sc.success_auc, sc.updates_per_s, sc.cpu_ms_per_update)
            rows.append([seq_name, n, *figs])
    real = [s for s in rows_by_seq if "#" not in s]
    for n in makers if real else ():
        rows.append(
            [
                "mean (real video)",
                n,
                sum(rows_by_seq[s][n].frames for s in real),
                float(np.mean([rows_by_seq[s][n].precision for s in real])),
                float(np.mean([rows_by_seq[s][n].success_auc for s in real])),
                float(np.mean([rows_by_seq[s][n].updates_per_s for s in real])),
                float(np.mean([rows_by_seq[s][n].cpu_ms_per_update for s in real])),
            ]
        )
    print_table(
        "Single-target tracking: init on frame 1 from ground truth; P@20 px, success AUC "
        "(21 IoU thresholds), update() calls per second",
        ["sequence", "tracker", "frames", "P@20", "AUC", "updates/s", "CPU ms/update"],
        rows,
    )
    figures["sequences"] = {
        s: {n: asdict(sc) for n, sc in scores.items()} for s, scores in rows_by_seq.items()
    }

    multi = multi_target_row(peers, args.targets, args.multi_frames, args.seed)
    print_table(
        f"Multi-target: {args.targets} targets, 640x480 synthetic, {args.multi_frames} frames",
        ["tracker", "ms/frame", "CPU ms/frame", "P@20"],
        [[n, v["ms_per_frame"], v["cpu_ms_per_frame"], v["precision"]] for n, v in multi.items()],
    )
    figures["multi_target"] = multi
    load = os.getloadavg()[0]
    print(f"load average {load:.2f} on {os.cpu_count()} cores during the run (1 min)")
    figures["load_average"] = load
    if note:
        figures["note"] = note
    write_json(args.json, figures)
    return 0
