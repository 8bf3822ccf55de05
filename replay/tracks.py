"""Recorded trajectories as a scene: MOT and SDD track files played as ground-truth frames.

A track file holds where real people, bikes and cars were, frame by frame, as boxes in pixels.
Played as a scene it yields the same `Frame`s with `truth` as the synthetic scene's
`truth_frames()` (a blank image: no pixels), with a fixed overhead georeference, so the engine, the
planners and the experiments fly on real motion unchanged.

Formats (told apart by their first line, or named):
- MOT (MOTChallenge, VisDrone, MDMT): `frame,id,x,y,w,h,...`, top-left corner and size. Frames are
  0- or 1-based: a file whose first frame is 0 is 0-based, otherwise 1-based (MOTChallenge's
  convention) unless `frame_base` says. A frame a target has no row in is a frame it is not seen.
- SDD (Stanford Drone Dataset): `track_id xmin ymin xmax ymax frame lost occluded generated
  "label"`, space separated. `lost = 1` rows are outside the view: not visible. `occluded = 1` rows
  (an agent under a tree or a roof, placed by the annotator) count as seen: lost is the only
  not-visible state (38 % of hyang_video13's rows are occluded, at most 8 % of the others').

Positions. The box centre is the target's position. SDD boxes are integer pixels interpolated
between hand-marked key frames, so frame-to-frame speeds jump (the 95th percentile of a track's
speeds is 1.4-4.9x its mean speed on the shared files). Each visible run of a track is smoothed
with a Gaussian of standard deviation `smooth_s` (0.25 s), extended beyond its ends by point
reflection so that straight motion stays straight up to them: that
brings the 95th percentile to 1.1-1.5x the mean (2.3x on nexus_video5, whose cars stop and go)
and moves a straight walk by well under a pixel. Where a target is not seen its position is
interpolated between the runs around (held before the first and after the last): SDD's lost rows
mostly repeat a frozen box, and the engine never counts a capture of a target the camera cannot
see (`in_frame` is False there).

Fragments. SDD ids are annotation segments; one agent could be split over two ids. A track whose
last visible row is followed within `JOIN_GAP_S` (or overlapped by up to `JOIN_OVERLAP_S`) by
another's first visible row, where the first one's recent velocity puts it within `JOIN_DIST_M`,
is the same agent and is joined (`Recording.joined` counts them). On the 17 shared SDD files
that joins 7 of 738 ids (deathCircle_video4, gates_video5, hyang_video12, hyang_video13 and
quad_video1 one each, gates_video7 two): rare, but without it one agent can be chosen twice.

Georeference: a nadir camera at `metres_per_pixel`, home (the drone's start) under the centre of
the frame; east grows with x, north against y. Times count from the scene's first frame.
"""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d

from pipeline.errors import SourceError
from pipeline.types import Box, Frame, Georeference, HomePoint, TruthTarget
from replay.mot import read_mot

SMOOTH_S = 0.25  # std of the Gaussian smoothing a visible run, s (see the module docstring)
JOIN_GAP_S = 1.0  # a fragment starting this long after another ended can be the same agent ...
JOIN_OVERLAP_S = 0.5  # ... or overlapping it by up to this long ...
JOIN_DIST_M = 1.0  # ... if it starts this close to where the other was heading
SDD_FPS = 30.0  # SDD videos are 30 fps
SCALES_FILE = "estimated_scales.yaml"  # SDD's metres per pixel, beside its annotation files


class TrackFormat(enum.Enum):
    MOT = "mot"
    SDD = "sdd"


@dataclass(frozen=True)
class RecordedTrack:
    """One agent over the frames from its first to its last row, every frame present."""

    agent_id: int
    label: str
    frames: np.ndarray  # (k,) consecutive frame numbers (0-based)
    centres: np.ndarray  # (k, 2) smoothed box centres, pixels
    sizes: np.ndarray  # (k, 2) box width and height, pixels
    visible: np.ndarray  # (k,) in the view (not lost)
    fragments: tuple[int, ...]  # the file's track ids joined into this agent

    def rows(self, f0: int, f1: int) -> slice:
        """Row slice of frames f0 .. f1 - 1 (clipped to the track)."""
        start = int(self.frames[0])
        return slice(max(0, f0 - start), max(0, f1 - start))

    def seen_throughout(self, f0: int, f1: int) -> bool:
        """In view in every frame f0 .. f1 - 1."""
        if f0 < self.frames[0] or f1 - 1 > self.frames[-1]:
            return False
        return bool(self.visible[self.rows(f0, f1)].all())


@dataclass(frozen=True)
class Recording:
    """A track file read, smoothed and georeferenced."""

    path: Path
    format: TrackFormat
    fps: float
    frame_size: tuple[int, int]  # width, height in pixels
    metres_per_pixel: float
    tracks: dict[int, RecordedTrack]
    joined: int = 0  # fragments joined into another id's agent
    first_frame: int = field(init=False)
    last_frame: int = field(init=False)

    def __post_init__(self) -> None:
        if not self.tracks:
            raise SourceError(f"{self.path}: no tracks")
        object.__setattr__(self, "first_frame", min(int(t.frames[0]) for t in self.tracks.values()))
        object.__setattr__(self, "last_frame", max(int(t.frames[-1]) for t in self.tracks.values()))

    @functools.cached_property
    def georef(self) -> Georeference:
        w, h = self.frame_size
        return Georeference.overhead(self.metres_per_pixel, (w / 2.0, h / 2.0), HomePoint())

    def ground(self, agent_id: int, f0: int, f1: int) -> np.ndarray:
        """(f1 - f0, 2) ground positions of an agent over frames f0 .. f1 - 1, held beyond its
        rows."""
        track = self.tracks[agent_id]
        idx = np.clip(np.arange(f0, f1) - int(track.frames[0]), 0, len(track.frames) - 1)
        return self.georef.to_ground(track.centres[idx])

    def mean_speed(self, agent_id: int, f0: int, f1: int) -> float:
        """Path length over time of an agent's smoothed positions in frames f0 .. f1 - 1, m/s."""
        g = self.ground(agent_id, f0, f1)
        if len(g) < 2:
            return 0.0
        return float(np.hypot(*np.diff(g, axis=0).T).sum() * self.fps / (len(g) - 1))


def detect_format(path: Path) -> TrackFormat:
    """MOT lines are comma separated; SDD lines are nine numbers and a quoted label."""
    try:
        with path.open(encoding="utf-8") as fh:
            line = next((ln.strip() for ln in fh if ln.strip() and not ln.startswith("#")), "")
    except OSError as exc:
        raise SourceError(f"cannot read track file {path}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise SourceError(f"cannot read track file {path}: not text ({exc.reason})") from exc
    if "," in line:
        return TrackFormat.MOT
    if line.endswith('"') and len(line.split()) >= 10:
        return TrackFormat.SDD
    raise SourceError(
        f"{path}: not a MOT (frame,id,x,y,w,h,...) or SDD (id xmin ymin xmax ymax frame lost "
        f'occluded generated "label") track file; first line {line[:60]!r}'
    )


def sdd_scale(path: Path, scales: Path | None = None) -> float:
    """Metres per pixel of an SDD file `<scene>_<video>.txt` from SDD's `estimated_scales.yaml`
    (`scene: video: scale:`), by default the one beside the file."""
    import yaml  # only SDD needs it

    scales = scales or path.with_name(SCALES_FILE)
    scene, _, video = path.stem.rpartition("_")
    try:
        table = yaml.safe_load(scales.read_text(encoding="utf-8"))
        value = float(table[scene][video]["scale"])
    except OSError as exc:
        raise SourceError(f"cannot read SDD scales {scales}: {exc.strerror}") from exc
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise SourceError(
            f"{scales} has no scale for {path.name} (looked up {scene!r} -> {video!r} -> scale)"
        ) from exc
    if not (value > 0 and math.isfinite(value)):
        raise SourceError(f"{scales}: scale of {scene} {video} must be positive, got {value}")
    return value


def reference_frame_size(path: Path) -> tuple[int, int] | None:
    """Width and height of the reference image beside a track file (`<stem>.jpg` or `.png`)."""
    from PIL import Image  # matplotlib's dependency; only for reading an image's header

    for ext in (".jpg", ".jpeg", ".png"):
        image = path.with_suffix(ext)
        if image.exists():
            try:
                with Image.open(image) as img:
                    return img.size
            except OSError as exc:
                raise SourceError(f"cannot read reference frame {image}: {exc}") from exc
    return None


def read_recording(
    path: str | Path,
    *,
    fmt: TrackFormat | None = None,
    metres_per_pixel: float | None = None,
    scales: Path | None = None,
    fps: float | None = None,
    frame_size: tuple[int, int] | None = None,
    frame_base: int | None = None,
    smooth_s: float = SMOOTH_S,
) -> Recording:
    """Read a track file. What is not given is read from beside it where it can be: the format
    from its first line, an SDD file's scale from `estimated_scales.yaml` and its frame size from
    its reference image; SDD runs at 30 fps. A MOT file needs the scale, fps and frame size."""
    path = Path(path)
    fmt = fmt or detect_format(path)
    if frame_size is None:
        frame_size = reference_frame_size(path)
    if frame_size is None:
        raise SourceError(f"{path}: no reference image beside it: give the frame size (WxH)")
    if metres_per_pixel is None:
        if fmt is not TrackFormat.SDD:
            raise SourceError(f"{path}: a MOT file needs --metres-per-pixel")
        metres_per_pixel = sdd_scale(path, scales)
    if fps is None:
        if fmt is not TrackFormat.SDD:
            raise SourceError(f"{path}: a MOT file needs --fps")
        fps = SDD_FPS
    if not (fps > 0 and math.isfinite(fps) and metres_per_pixel > 0):
        raise SourceError(f"{path}: fps and metres per pixel must be positive")
    raw = _read_sdd(path) if fmt is TrackFormat.SDD else _read_mot(path, frame_base)
    raw, joined = join_fragments(raw, fps, metres_per_pixel)
    sigma = smooth_s * fps
    tracks = {aid: _build(aid, rows, sigma) for aid, rows in raw.items()}
    return Recording(path, fmt, float(fps), frame_size, float(metres_per_pixel), tracks, joined)


# -- reading ---------------------------------------------------------------------------------------

# One file track before smoothing: frame -> (x, y, w, h, visible), the label and the ids.
_Rows = tuple[dict[int, tuple[float, float, float, float, bool]], str, tuple[int, ...]]


def _read_sdd(path: Path) -> dict[int, _Rows]:
    out: dict[int, _Rows] = {}
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SourceError(f"cannot read SDD file {path}: {exc}") from exc
    for lineno, line in enumerate(lines, 1):
        if not line.strip():
            continue
        parts = line.split()
        try:
            tid, x0, y0, x1, y1, frame, lost = (int(v) for v in parts[:7])
            label = line.split('"')[1]
        except (ValueError, IndexError):
            raise SourceError(
                f"{path}:{lineno}: expected id xmin ymin xmax ymax frame lost occluded generated "
                f'"label", got {line[:60]!r}'
            ) from None
        rows = out.setdefault(tid, ({}, label, (tid,)))[0]
        if frame in rows:
            raise SourceError(f"{path}:{lineno}: track {tid} appears twice in frame {frame}")
        rows[frame] = (x0, y0, x1 - x0, y1 - y0, lost == 0)
    if not out:
        raise SourceError(f"{path}: no annotations")
    return out


def _read_mot(path: Path, frame_base: int | None) -> dict[int, _Rows]:
    tracks = read_mot(path)
    base = frame_base
    if base is None:  # MOTChallenge counts from 1; MDMT and others from 0
        base = 0 if min(int(t.frames[0]) for t in tracks.values()) == 0 else 1
    out: dict[int, _Rows] = {}
    for tid, t in tracks.items():
        rows: dict[int, tuple[float, float, float, float, bool]] = {}
        for f, b in zip(t.frames, t.boxes, strict=True):
            x, y, w, h = (float(v) for v in b)
            rows[int(f) - base] = (x, y, w, h, True)
        if min(rows) < 0:
            raise SourceError(f"{path}: frame numbers below the {base}-based first frame")
        out[tid] = (rows, "", (tid,))
    return out


def join_fragments(
    raw: dict[int, _Rows], fps: float, metres_per_pixel: float
) -> tuple[dict[int, _Rows], int]:
    """Join tracks that continue one another (see the module docstring); returns the tracks by
    their first id and how many were joined into another."""

    def seen(rows: dict) -> list[int]:
        return sorted(f for f, r in rows.items() if r[4])

    gap, overlap = round(JOIN_GAP_S * fps), round(JOIN_OVERLAP_S * fps)
    reach_px = JOIN_DIST_M / metres_per_pixel
    starts = {}
    for tid, (rows, _, _) in raw.items():
        s = seen(rows)
        if s:
            starts[tid] = s[0]
    tracks, joined = dict(raw), 0
    for tid in sorted(raw):
        if tid not in tracks:
            continue
        while True:
            rows, label, ids = tracks[tid]
            s = seen(rows)
            if len(s) < 2:
                break
            end = s[-1]
            back = s[max(0, len(s) - 1 - round(0.5 * fps))]
            (xe, ye), (xb, yb) = _centre(rows[end]), _centre(rows[back])
            v = ((xe - xb) / max(end - back, 1), (ye - yb) / max(end - back, 1))  # px per frame
            best, best_d = None, reach_px
            for other, f0 in starts.items():
                if other == tid or other not in tracks or not -overlap <= f0 - end <= gap:
                    continue
                px, py = xe + v[0] * (f0 - end), ye + v[1] * (f0 - end)
                d = math.hypot(*(np.subtract(_centre(tracks[other][0][f0]), (px, py))))
                if d <= best_d:
                    best, best_d = other, d
            if best is None:
                break
            rest = tracks.pop(best)
            merged = {f: r for f, r in rows.items() if f <= end}
            merged.update({f: r for f, r in rest[0].items() if f > end})
            tracks[tid] = (merged, label, ids + rest[2])
            starts.pop(best)
            joined += 1
    return tracks, joined


def _centre(row: tuple) -> tuple[float, float]:
    return row[0] + row[2] / 2.0, row[1] + row[3] / 2.0


def _build(agent_id: int, raw: _Rows, sigma: float) -> RecordedTrack:
    rows, label, ids = raw
    f0, f1 = min(rows), max(rows) + 1
    frames = np.arange(f0, f1)
    table = np.full((f1 - f0, 5), np.nan)
    for f, r in rows.items():
        table[f - f0] = r
    present = ~np.isnan(table[:, 0])
    visible = present & (table[:, 4] == 1)
    centres = np.column_stack([table[:, 0] + table[:, 2] / 2, table[:, 1] + table[:, 3] / 2])
    sizes = table[:, 2:4].copy()
    for a, b in visible_runs(visible):
        if sigma > 0 and b - a > 1:
            centres[a:b] = _smooth(centres[a:b], sigma)
    seen = np.flatnonzero(visible)
    if len(seen) == 0:
        seen = np.flatnonzero(present)
    for k in range(2):  # unseen frames: between the runs around, held before and after
        centres[:, k] = np.interp(frames, frames[seen], centres[seen, k])
        sizes[:, k] = np.interp(frames, frames[seen], sizes[seen, k])
    return RecordedTrack(agent_id, label, frames, centres, sizes, visible, ids)


def _smooth(points: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing of a run of points, extended beyond its ends by point reflection
    (x_{-k} = 2 x_0 - x_k): a straight walk stays straight up to its ends, where holding the end
    value would pull them back by about 0.4 sigma |v|."""
    n = math.ceil(4 * sigma)
    padded = np.pad(points, ((n, n), (0, 0)), mode="reflect", reflect_type="odd")
    return gaussian_filter1d(padded, sigma, axis=0, mode="nearest")[n : n + len(points)]


def visible_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of every run of True (of a track's `visible`: the runs it is seen)."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


# -- a window of it as a scene --------------------------------------------------------------------


class RecordedScene:
    """Frames `start` .. `stop` - 1 of a recording with ground truth of the chosen agents only
    (truth ids 0 .. K - 1 in the order given), like `SyntheticScene.truth_frames()`. Frames past
    the recording's last one see no agent (each held where it was last annotated)."""

    def __init__(self, recording: Recording, agents: Sequence[int], start: int, stop: int) -> None:
        missing = [a for a in agents if a not in recording.tracks]
        if missing:
            raise SourceError(f"{recording.path}: no agent {missing[0]}")
        if stop <= start:
            raise SourceError(f"{recording.path}: an empty window {start} .. {stop}")
        self.recording, self.agents, self.start, self.stop = recording, tuple(agents), start, stop
        self.times = np.arange(stop - start) / recording.fps
        self._pos = np.stack([recording.ground(a, start, stop) for a in self.agents], axis=1)
        self._vel = (
            np.gradient(self._pos, self.times, axis=0)
            if len(self.times) > 1
            else (np.zeros_like(self._pos))
        )

    def __len__(self) -> int:
        return self.stop - self.start

    def __iter__(self) -> Iterator[Frame]:
        return self.truth_frames()

    def trajectories(self) -> np.ndarray:
        """Every chosen agent's ground position in every frame (frames x agents x 2, m)."""
        return self._pos.copy()

    def truth(self, i: int) -> tuple[TruthTarget, ...]:
        rec, f = self.recording, self.start + i
        mpp = rec.metres_per_pixel
        out = []
        for k, agent in enumerate(self.agents):
            track = rec.tracks[agent]
            j = f - int(track.frames[0])
            row = min(max(j, 0), len(track.frames) - 1)
            seen = 0 <= j < len(track.frames) and bool(track.visible[j])
            (cx, cy), (w, h) = track.centres[row], track.sizes[row]
            ve, vn = self._vel[i, k]
            out.append(
                TruthTarget(
                    target_id=k + 1,  # ids start at 1, as the synthetic scene's and the console's
                    box=Box.from_center(float(cx), float(cy), float(w), float(h)),
                    velocity_px=(float(ve / mpp), float(-vn / mpp)),
                    position_m=(float(self._pos[i, k, 0]), float(self._pos[i, k, 1])),
                    velocity_m=(float(ve), float(vn)),
                    in_frame=seen,
                )
            )
        return tuple(out)

    def truth_frames(self) -> Iterator[Frame]:
        w, h = self.recording.frame_size
        blank = np.broadcast_to(np.zeros(1, np.uint8), (h, w, 3))
        georef = self.recording.georef
        for i in range(len(self)):
            yield Frame(i, float(self.times[i]), blank, georef, self.truth(i))


@dataclass(frozen=True)
class Window:
    """K agents seen throughout frames `start` .. `start` + `length` - 1 of a recording."""

    start: int
    length: int
    agents: tuple[int, ...]


def find_windows(
    recording: Recording,
    targets: int,
    window_s: float,
    *,
    step_s: float = 5.0,
    min_speed: float = 0.5,
) -> list[Window]:
    """Every window the experiment flies, deterministically: starts every `step_s` from the first
    frame; at each, the agents not chosen before that are in view in every frame of the next
    `window_s` and move at `min_speed` m/s or more on average over it; if there are `targets` of
    them, the lowest ids are chosen (no agent is used twice, so windows are independent
    samples)."""
    if targets < 1 or not window_s > 0 or not step_s > 0:
        raise SourceError("windows need at least one target and positive lengths")
    fps = recording.fps
    length, step = round(window_s * fps), max(1, round(step_s * fps))
    used: set[int] = set()
    out = []
    for start in range(recording.first_frame, recording.last_frame + 2 - length, step):
        stop = start + length
        chosen = []
        for agent in sorted(set(recording.tracks) - used):
            if recording.tracks[agent].seen_throughout(start, stop) and (
                recording.mean_speed(agent, start, stop) >= min_speed
            ):
                chosen.append(agent)
                if len(chosen) == targets:
                    break
        if len(chosen) == targets:
            out.append(Window(start, length, tuple(chosen)))
            used.update(chosen)
    return out
