"""`uavgcs bench tracking`: the project's KCF against OpenCV's KCF and CSRT, OTB protocol.

Each tracker starts on frame 1 from the ground-truth box and tracks the rest, never re-initialised.
Scores, over the frames after the first:
- precision = share of frames with ground truth whose centre error is at most 20 px; success
  AUC = mean over 21 IoU thresholds 0, 0.05, ..., 1 of the share of those frames whose IoU
  exceeds the threshold (OTB's curve). Frames whose ground truth is NaN (target hidden or out of
  view, the UAV123 convention) are left out of both.
- false-loss rate = share of the frames where the target is plainly visible (ground truth inside
  the frame and, centred on each other, IoU > 0.5 with the tracker's last good box: the size the
  tracker should look for) that the tracker reports lost.
- hidden-and-lost = share of the NaN frames that the tracker reports lost (it should).
- re-acquisitions: frames reported found right after a lost one; a re-acquisition is wrong when
  the target is hidden then or the box is more than 20 px from it.
- confidence AUC = the ROC AUC of the tracker's confidence at telling frames with IoU > 0.3 from
  frames with IoU < 0.3: 1 when the confidence predicts failure perfectly, 0.5 when it says
  nothing. OpenCV's trackers report only found or lost, which stands in for their confidence.
Updates per second count `update()` calls only: each tracker runs alone over a sequence, every
frame decoded (or rendered) before the update that gets it. OpenCV's trackers come from
opencv-contrib-python-headless, a benchmark peer that is never a runtime dependency.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
from scipy.stats import rankdata

from gcs.bench.reference import SEQUENCES, present
from gcs.bench.report import print_table, write_json
from pipeline.errors import SourceError
from pipeline.kcf import KCFParams, KCFTracker
from pipeline.tracking import MultiTargetTracker
from pipeline.types import Box
from replay.output_files import write_text
from replay.sequence import ImageSequence, find_sequences

PRECISION_PX = 20.0
IOU_THRESHOLDS = np.linspace(0.0, 1.0, 21)
CONFIDENCE_IOU = 0.3  # the confidence AUC tells frames above this IoU from frames below it
VISIBLE_SIZE_IOU = 0.5  # a target this close to the last good box's size is plainly visible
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
    frames: int  # frames scored (with ground truth)
    false_loss_rate: float = float("nan")  # visible-target frames reported lost
    hidden_lost_rate: float = float("nan")  # hidden-target frames reported lost
    reacquisitions: int = 0
    wrong_reacquisitions: int = 0
    confidence_auc: float = float("nan")  # ROC AUC of confidence, IoU > 0.3 vs < 0.3
    updates: int = 0  # update() calls timed (hidden-target frames too)


@dataclass
class Run:
    """What a tracker said on every frame after the first, and the time its updates took."""

    boxes: list[Box] = field(default_factory=list)
    found: list[bool] = field(default_factory=list)
    confidence: list[float] = field(default_factory=list)
    wall_s: float = 0.0
    cpu_s: float = 0.0

    def to_json(self) -> dict[str, object]:
        return {
            "boxes": [b.as_tuple() for b in self.boxes],
            "found": self.found,
            "confidence": self.confidence,
            "wall_s": self.wall_s,
            "cpu_s": self.cpu_s,
        }

    @classmethod
    def from_json(cls, data: dict) -> Run:
        return cls(
            [Box(*b) for b in data["boxes"]],
            [bool(v) for v in data["found"]],
            [float(v) for v in data["confidence"]],
            float(data["wall_s"]),
            float(data["cpu_s"]),
        )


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
    """An OpenCV tracker behind the common interface: integer boxes in, float boxes out; its
    found/lost flag is its confidence (it reports nothing finer)."""

    def __init__(self, create: Callable[[], Any]) -> None:
        self._tracker = create()  # cv2.TrackerKCF or TrackerCSRT: their stubs share no type
        self._box = (0.0, 0.0, 0.0, 0.0)
        self.confidence = 1.0

    def init(self, image: np.ndarray, box: tuple[float, float, float, float]) -> None:
        x, y, w, h = box
        self._box = box
        self._tracker.init(image, (round(x), round(y), max(round(w), 1), max(round(h), 1)))

    def update(self, image: np.ndarray) -> tuple[bool, Sequence[float]]:
        try:
            ok, box = self._tracker.update(image)
        except cv2.error:
            ok = False
        if ok:
            x, y, w, h = (float(v) for v in box)
            self._box = (x, y, w, h)
        self.confidence = float(bool(ok))
        return bool(ok), self._box


def opencv_peers() -> tuple[dict[str, Callable[[], Tracker]], str | None]:
    """OpenCV's KCF and CSRT when this cv2 has them, else a note saying why they are missing."""
    makers: dict[str, Callable[[], Tracker]] = {}
    for name, attr in (("OpenCV KCF", "TrackerKCF"), ("OpenCV CSRT", "TrackerCSRT")):
        create = getattr(cv2, f"{attr}_create", None) or getattr(
            getattr(cv2, attr, None), "create", None
        )
        if create is not None:
            makers[name] = functools.partial(_OpenCVTracker, create)
    note = None
    if not makers:
        note = (
            f"OpenCV {cv2.__version__} here has no TrackerKCF/TrackerCSRT (they are in "
            "opencv-contrib-python-headless; run the bench from a venv that has it, see the "
            "README): showing the project's tracker alone"
        )
    return makers, note


def accuracy(boxes: Sequence[Box], truth: Sequence[Box | None]) -> tuple[float, float, int]:
    """OTB precision@20 and success AUC of `boxes` against `truth` (None: frame not scored),
    and the number of frames scored."""
    errors, ious = [], []
    for box, gt in zip(boxes, truth, strict=True):
        if gt is None:
            continue
        errors.append(_centre_error(box, gt))
        ious.append(box.iou(gt))
    if not errors:
        return float("nan"), float("nan"), 0
    err, iou = np.array(errors), np.array(ious)
    success = [(iou > t).mean() for t in IOU_THRESHOLDS]
    return float((err <= PRECISION_PX).mean()), float(np.mean(success)), len(errors)


def _centre_error(a: Box, b: Box) -> float:
    return float(np.hypot(a.center[0] - b.center[0], a.center[1] - b.center[1]))


def loss_figures(
    run: Run, truth: Sequence[Box | None], frame_size: tuple[int, int] | None
) -> tuple[float, float, int, int]:
    """False-loss rate, hidden-and-lost rate, re-acquisitions and wrong ones (module docstring).

    `truth[0]` is the first frame's (the start box); `run` covers the frames after it.
    `frame_size` (w, h) tells a target in the frame from one outside it (None: all inside).
    """
    last_good = truth[0]
    visible = false_lost = hidden = hidden_lost = reacq = wrong = 0
    was_found = True
    for box, found, gt in zip(run.boxes, run.found, truth[1:], strict=True):
        if gt is None:
            hidden += 1
            hidden_lost += not found
        elif _plainly_visible(gt, last_good, frame_size):
            visible += 1
            false_lost += not found
        if found and not was_found:
            reacq += 1
            wrong += gt is None or _centre_error(box, gt) > PRECISION_PX
        if found:
            last_good = box
        was_found = found
    return (
        false_lost / visible if visible else float("nan"),
        hidden_lost / hidden if hidden else float("nan"),
        reacq,
        wrong,
    )


def _plainly_visible(gt: Box, last_good: Box | None, frame_size: tuple[int, int] | None) -> bool:
    cx, cy = gt.center
    if frame_size is not None and not (0 <= cx < frame_size[0] and 0 <= cy < frame_size[1]):
        return False
    if last_good is None:
        return True
    # Centred on each other, the IoU of two boxes is that of their sizes alone.
    inter = min(gt.w, last_good.w) * min(gt.h, last_good.h)
    return inter / (gt.w * gt.h + last_good.w * last_good.h - inter) > VISIBLE_SIZE_IOU


def confidence_auc(run: Run, truth: Sequence[Box | None]) -> float:
    """ROC AUC of the confidence telling IoU > 0.3 frames from IoU < 0.3 ones (Mann-Whitney U,
    ties counted half); NaN when the frames are all on one side."""
    conf, good = [], []
    for box, c, gt in zip(run.boxes, run.confidence, truth[1:], strict=True):
        if gt is None:
            continue
        iou = box.iou(gt)
        if iou == CONFIDENCE_IOU:
            continue
        conf.append(c)
        good.append(iou > CONFIDENCE_IOU)
    pos = int(np.sum(good))
    neg = len(good) - pos
    if pos == 0 or neg == 0:
        return float("nan")
    ranks = rankdata(conf)
    u = ranks[np.array(good)].sum() - pos * (pos + 1) / 2
    return float(u / (pos * neg))


def score(
    boxes: Sequence[Box],
    truth: Sequence[Box | None],
    watch: Stopwatch,
) -> Score:
    """Accuracy plus the update rate measured by `watch` (boxes and truth frame by frame)."""
    precision, auc, frames = accuracy(boxes, truth)
    n = max(len(boxes), 1)
    rate = len(boxes) / watch.wall if watch.wall > 0 else float("inf")
    return Score(precision, auc, rate, 1e3 * watch.cpu / n, frames, updates=len(boxes))


def score_run(
    run: Run, truth: Sequence[Box | None], frame_size: tuple[int, int] | None = None
) -> Score:
    """Every figure of one tracker's run; `truth` starts at the first (start) frame."""
    watch = Stopwatch()
    watch.wall, watch.cpu = run.wall_s, run.cpu_s
    base = score(run.boxes, truth[1 : len(run.boxes) + 1], watch)
    false_loss, hidden_lost, reacq, wrong = loss_figures(run, truth, frame_size)
    return Score(
        **{
            **asdict(base),
            "false_loss_rate": false_loss,
            "hidden_lost_rate": hidden_lost,
            "reacquisitions": reacq,
            "wrong_reacquisitions": wrong,
            "confidence_auc": confidence_auc(run, truth),
        }
    )


def track_sequence(
    tracker: Tracker, frames: Iterable[np.ndarray], truth: Sequence[Box | None]
) -> Run:
    """Init on the first frame from its truth, update on every other frame."""
    if truth[0] is None:
        raise SourceError("the first frame has no ground-truth box to start from")
    frame_iter = iter(frames)
    tracker.init(next(frame_iter), truth[0].as_tuple())
    run = Run()
    watch = Stopwatch()
    for image in frame_iter:  # decoded before the clock starts
        with watch:
            found, box = tracker.update(image)
        run.boxes.append(Box(*(float(v) for v in box)))
        run.found.append(bool(found))
        run.confidence.append(float(getattr(tracker, "confidence", float(bool(found)))))
    run.wall_s, run.cpu_s = watch.wall, watch.cpu
    return run


@dataclass(frozen=True)
class BenchSequence:
    """One sequence as the bench runs it: frames made afresh per tracker, truth, a cache key."""

    name: str
    frames: Callable[[], Iterable[np.ndarray]]
    truth: Sequence[Box | None]
    frame_size: tuple[int, int] | None  # (w, h)
    key: str | None = None  # identifies the frames for the peer cache (None: never cached)


def real_sequence(seq: ImageSequence, half_res: bool) -> BenchSequence:
    """A sequence from disk; with `half_res` every frame and box at half size (a downlink's)."""
    assert seq.truth is not None
    first = seq.read(0)
    h, w = first.shape[:2]
    key = f"{seq.paths[0].parent.resolve()}|{len(seq)}|half={half_res}"
    if not half_res:
        return BenchSequence(seq.name, seq.images, seq.truth, (w, h), key)
    size = (w // 2, h // 2)
    sx, sy = size[0] / w, size[1] / h

    def frames() -> Iterable[np.ndarray]:
        for image in seq.images():
            yield cv2.resize(image, size, interpolation=cv2.INTER_AREA)

    truth = [None if b is None else Box(b.x * sx, b.y * sy, b.w * sx, b.h * sy) for b in seq.truth]
    return BenchSequence(seq.name, frames, truth, size, key)


class PeerCache:
    """Peer runs kept as JSON files, one per sequence and peer, so that tuning the project's
    tracker does not rerun CSRT; the reported run is made without one."""

    def __init__(self, folder: Path | None) -> None:
        self.folder = folder
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)

    def _path(self, seq: BenchSequence, tracker: str) -> Path | None:
        if self.folder is None or seq.key is None:
            return None
        digest = hashlib.sha1(f"{seq.key}|{tracker}|{cv2.__version__}".encode()).hexdigest()[:16]
        return self.folder / f"{seq.name}-{tracker.replace(' ', '_')}-{digest}.json"

    def get(self, seq: BenchSequence, tracker: str) -> Run | None:
        path = self._path(seq, tracker)
        if path is None or not path.is_file():
            return None
        return Run.from_json(json.loads(path.read_text()))

    def put(self, seq: BenchSequence, tracker: str, run: Run) -> None:
        path = self._path(seq, tracker)
        if path is not None:
            write_text(path, json.dumps(run.to_json()))  # whole or not at all: a kill mid-write


def run_each(
    makers: dict[str, Callable[[], Tracker]],
    seq: BenchSequence,
    cache: PeerCache | None = None,
) -> dict[str, Score]:
    """Each tracker alone over the sequence's frames (made afresh for each); only `update()` is
    timed, and no other tracker's threads or caches run in between. Peers come from `cache`
    when it holds them."""
    scores = {}
    for name, make in makers.items():
        cached = cache.get(seq, name) if cache is not None and name != OURS else None
        run = cached or track_sequence(make(), seq.frames(), seq.truth)
        if cache is not None and cached is None and name != OURS:
            cache.put(seq, name, run)
        scores[name] = score_run(run, seq.truth, seq.frame_size)
    return scores


def synthetic_sequences(
    scenarios: Sequence[str], frames: int, seed: int
) -> Iterable[BenchSequence]:
    """One sequence per target of each scenario, rendered up front."""
    from replay.scenario import load_scenario
    from replay.synthetic import SyntheticScene

    for name in scenarios:
        scene = SyntheticScene(load_scenario(name), seed=seed)
        rendered = [scene.frame(i) for i in range(min(frames, len(scene)))]
        images = [f.image for f in rendered]
        size = (scene.spec.width, scene.spec.height)
        for k in range(scene.spec.target_count):
            truth = [_visible_truth(f.truth, k) for f in rendered]
            if truth[0] is not None:
                yield BenchSequence(f"{name}#{k}", functools.partial(iter, images), truth, size)


def _visible_truth(truth: Sequence | None, k: int) -> Box | None:
    if not truth:
        return None
    t = truth[k]
    return t.box if t.in_frame and t.occluded < 0.5 else None


def multi_target_row(
    peers: dict[str, Callable[[], Tracker]],
    targets: int,
    frames: int,
    seed: int,
    params: KCFParams | None = None,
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

    multi = MultiTargetTracker(params)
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


_COLUMNS = [
    "frames",
    "P@20",
    "AUC",
    "false loss",
    "hidden+lost",
    "re-acq (wrong)",
    "conf AUC",
    "updates/s",
    "CPU ms/update",
]


TRACKING_COLUMNS = {
    "sequence / tracker": "the video, and who tracked its target (peers: OpenCV's KCF and CSRT)",
    "frames": "frames scored (those with ground truth)",
    "P@20": "share of frames whose box centre is within 20 px of the truth's",
    "AUC": "area under the success curve: share of frames over each of 21 IoU thresholds",
    "false loss": "share of frames with the target in view that the tracker called lost",
    "hidden+lost": "share of frames with the target hidden that it called lost (higher: better)",
    "re-acq (wrong)": "times it found the target again after a loss (of those, on the wrong thing)",
    "conf AUC": "ROC AUC of its confidence telling frames with IoU > 0.3 from frames below",
    "updates/s / CPU ms/update": "wall-clock updates a second, process CPU time an update",
}


def _row(sc: Score) -> list[object]:
    return [
        sc.frames,
        sc.precision,
        sc.success_auc,
        sc.false_loss_rate,
        sc.hidden_lost_rate,
        f"{sc.reacquisitions} ({sc.wrong_reacquisitions})",
        sc.confidence_auc,
        sc.updates_per_s,
        sc.cpu_ms_per_update,
    ]


def mean_score(scores: Sequence[Score]) -> Score:
    """The per-sequence mean of every figure (NaNs, figures a sequence has not, left out);
    counts are summed."""

    def mean(values: Iterable[float]) -> float:
        kept = [v for v in values if not np.isnan(v)]
        return float(np.mean(kept)) if kept else float("nan")

    return Score(
        precision=mean(s.precision for s in scores),
        success_auc=mean(s.success_auc for s in scores),
        updates_per_s=mean(s.updates_per_s for s in scores),
        cpu_ms_per_update=mean(s.cpu_ms_per_update for s in scores),
        frames=sum(s.frames for s in scores),
        false_loss_rate=mean(s.false_loss_rate for s in scores),
        hidden_lost_rate=mean(s.hidden_lost_rate for s in scores),
        reacquisitions=sum(s.reacquisitions for s in scores),
        wrong_reacquisitions=sum(s.wrong_reacquisitions for s in scores),
        confidence_auc=mean(s.confidence_auc for s in scores),
        updates=sum(s.updates for s in scores),
    )


def _folders(args: argparse.Namespace) -> list[Path]:
    if args.data:
        for folder in args.data:
            if not folder.is_dir():
                raise SourceError(f"sequence folder {folder} does not exist")
        return list(args.data)
    return present(SEQUENCES, "the real-video rows", "--data DIR")


def run(args: argparse.Namespace) -> int:
    peers, note = opencv_peers()
    if note:
        print(note)
    params = KCFParams(workers=args.workers)
    makers: dict[str, Callable[[], Tracker]] = {OURS: lambda: KCFTracker(params), **peers}
    cache = PeerCache(args.peer_cache) if args.peer_cache else None
    scenarios = args.scenarios or ["paper-single", "crossing"]
    scenarios = [s for s in scenarios if s != "none"]

    rows_by_seq: dict[str, dict[str, Score]] = {}
    groups: dict[str, list[str]] = {}  # folder -> its sequences
    sizes: dict[str, tuple[int, int] | None] = {}
    for folder in _folders(args):
        for seq in find_sequences(folder):
            if not seq.truth:
                print(f"note: {seq.name} has no ground truth, skipped")
                continue
            if seq.name in rows_by_seq:
                raise SourceError(f"two sequences are named {seq.name}; rename one")
            bench_seq = real_sequence(seq, args.half_res)
            rows_by_seq[seq.name] = run_each(makers, bench_seq, cache)
            groups.setdefault(str(folder), []).append(seq.name)
            sizes[seq.name] = bench_seq.frame_size
    for bench_seq in synthetic_sequences(scenarios, args.frames, args.seed):
        rows_by_seq[bench_seq.name] = run_each(makers, bench_seq)

    real = [s for names in groups.values() for s in names]
    means: dict[str, dict[str, Score]] = {}
    if len(groups) > 1:
        for group, names in groups.items():
            means[f"mean ({Path(group).name})"] = {
                n: mean_score([rows_by_seq[s][n] for s in names]) for n in makers
            }
    if real:
        means["mean (real video)"] = {
            n: mean_score([rows_by_seq[s][n] for s in real]) for n in makers
        }
    rows: list[list[object]] = []
    for seq_name, scores in {**rows_by_seq, **means}.items():
        rows.extend([seq_name, n, *_row(sc)] for n, sc in scores.items())
    res = " at half resolution" if args.half_res else ""
    print_table(
        f"Single-target tracking{res}: init on frame 1 from ground truth; P@20 px, success AUC "
        "(21 IoU thresholds), false-loss and hidden-and-lost rates, re-acquisitions (wrong ones), "
        "confidence ROC AUC (IoU > 0.3 vs < 0.3), update() calls per second",
        ["sequence", "tracker", *_COLUMNS],
        rows,
        explain=TRACKING_COLUMNS,
    )
    figures: dict[str, object] = {
        "half_res": args.half_res,
        "workers": args.workers,
        "sequences": {
            s: {n: asdict(sc) for n, sc in scores.items()} for s, scores in rows_by_seq.items()
        },
        "frame_size": sizes,
        "means": {m: {n: asdict(sc) for n, sc in sc_.items()} for m, sc_ in means.items()},
        "multi_target": {},
    }
    speed = _speed_by_size(rows_by_seq, sizes, makers)
    for size, per_tracker in speed.items():
        line = ", ".join(f"{n} {v:.0f}" for n, v in per_tracker.items())
        print(f"updates/s over the {size} sequences (frames / total update time): {line}")
    figures["updates_per_s_by_size"] = speed

    if args.multi_frames > 0:
        multi = multi_target_row(peers, args.targets, args.multi_frames, args.seed, params)
        print_table(
            f"Multi-target: {args.targets} targets, 640x480 synthetic, {args.multi_frames} frames",
            ["tracker", "ms/frame", "CPU ms/frame", "P@20"],
            [
                [n, v["ms_per_frame"], v["cpu_ms_per_frame"], v["precision"]]
                for n, v in multi.items()
            ],
            explain={
                "tracker": "one tracker per target, all updated on every frame",
                "ms/frame / CPU ms/frame": "wall-clock and process CPU time to update every "
                "target once",
                "P@20": TRACKING_COLUMNS["P@20"],
            },
        )
        figures["multi_target"] = multi
    load = os.getloadavg()[0]
    print(f"load average {load:.2f} on {os.cpu_count()} cores during the run (1 min)")
    figures["load_average"] = load
    if cache is not None:
        figures["peer_cache"] = str(args.peer_cache)
        print(f"note: peer runs read from or kept in {args.peer_cache}")
    if note:
        figures["note"] = note
    write_json(args.json, figures)
    return 0


def _speed_by_size(
    rows_by_seq: dict[str, dict[str, Score]],
    sizes: dict[str, tuple[int, int] | None],
    makers: dict[str, Callable[[], Tracker]],
) -> dict[str, dict[str, float]]:
    """Per frame size of the real sequences, each tracker's updates over its total update time."""
    out: dict[str, dict[str, float]] = {}
    for size in sorted({s for s in sizes.values() if s is not None}, reverse=True):
        names = [s for s, v in sizes.items() if v == size]
        label = f"{size[0]}x{size[1]}"
        out[label] = {}
        for n in makers:
            scores = [rows_by_seq[s][n] for s in names]
            updates = sum(sc.updates for sc in scores)
            seconds = sum(sc.updates / sc.updates_per_s for sc in scores)
            out[label][n] = updates / seconds if seconds > 0 else float("inf")
    return out
