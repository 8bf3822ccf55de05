"""The report of one replay: a Markdown page of metrics and two PNG plots beside it."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pipeline.errors import GcsError
from replay.output_files import write_text
from replay.plots import Flight, plot_mission, plot_tracking_error

if TYPE_CHECKING:
    from gcs.replay_run import ReplayOutcome

TRAJECTORIES = "trajectories.png"
TRACKING_ERROR = "tracking_error.png"


def write_report(folder: Path, outcome: ReplayOutcome) -> Path:
    """report.md plus trajectories.png (the paper's Fig. 4 layout: drone and estimated target
    tracks in ground metres over the first frame) and, with ground truth, tracking_error.png
    (centre error of each target over time). Target ids are the console's and the engine's."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GcsError(f"cannot create report folder {folder}: {exc.strerror}") from exc
    s = outcome.summary
    figures = []
    if outcome.first_frame is not None:
        tracks = {tid: np.array(points) for tid, points in outcome.target_tracks.items()}
        t = s["mission_time_s"]
        note = f"mission {t:.1f} s" if t is not None else "mission not finished"
        plot_mission(
            folder / TRAJECTORIES,
            tracks,
            [Flight.of("drone", outcome.result, note=note)],
            title=f"{Path(s['recording']).name}: drone path and estimated target tracks",
            background=outcome.first_frame,
        )
        figures.append(("Trajectories", TRAJECTORIES))
    if outcome.tracking_errors:
        plot_tracking_error(folder / TRACKING_ERROR, outcome.tracking_errors)
        figures.append(("Tracking error", TRACKING_ERROR))
    path = folder / "report.md"
    write_text(path, _markdown(s, figures))
    return path


METRIC_MEANINGS = {
    "frames skipped (undecodable)": "frames the recording holds that could not be decoded",
    "mission time": "from the start of the mission to the drone home again (- : it did not "
    "get home)",
    "path length": "the drone's flown path, in ground metres",
    "re-plans": "times the tour was planned again as the predictions changed",
    "ended by": "what ended the replay: complete, the recording's end, or an error",
    "tracking precision @ 20 px": "share of frames whose box centre is within 20 px of the "
    "ground truth's",
    "tracking success AUC": "area under the success curve: the share of frames whose box "
    "overlaps the truth's over each of 21 IoU thresholds, averaged",
}
TARGET_MEANING = "the target's id, the same in the console, the events, the JSON and the plots"
CAUGHT_MEANING = "the recording's time when the drone reached it, s"


def _markdown(s: dict, figures: list[tuple[str, str]]) -> str:
    def num(value: float | None, unit: str = "", digits: int = 1) -> str:
        return "-" if value is None else f"{value:.{digits}f}{unit}"

    rows = [
        ("frames replayed", str(s["frames"])),
        ("frames skipped (undecodable)", str(s["frames_skipped"])),
        ("targets visited", f"{s['targets_visited']} of {s['targets_total']}"),
        ("mission time", num(s["mission_time_s"], " s")),
        ("path length", num(s["distance_m"], " m")),
        ("re-plans", str(s["replans"])),
        ("returned home / landed", f"{s['returned_home']} / {s['landed']}"),
        ("ended by", s["ended_by"]),
    ]
    if "precision20" in s:
        rows += [
            ("tracking precision @ 20 px", num(s["precision20"], digits=3)),
            ("tracking success AUC", num(s["success_auc"], digits=3)),
        ]
    lines = [
        f"# Replay of {Path(s['recording']).name}",
        "",
        f"Topic `{s['topic']}`, georeference: {s['georeference']}.",
        "",
        "| metric | value |",
        "|---|---|",
        *(f"| {k} | {v} |" for k, v in rows),
        "",
        *(f"- **{k}**: {meaning}" for k, meaning in METRIC_MEANINGS.items() if k in dict(rows)),
        "",
    ]
    if s["visits"]:
        lines += ["## Visits", "", "| target | caught at |", "|---|---|"]
        lines += [f"| {v['target_id']} | {v['time_s']:.1f} s |" for v in s["visits"]]
        lines += ["", f"- **target**: {TARGET_MEANING}", f"- **caught at**: {CAUGHT_MEANING}", ""]
    if s["not_visited"]:
        lines += ["## Not visited", ""]
        lines += [f"- target {k}: {why}" for k, why in s["not_visited"].items()]
        lines.append("")
    notes = ([s["damage"]] if s["damage"] else []) + s["corrupt_chunks"] + s["notes"]
    if notes:
        lines += ["## Notes on the recording", "", *(f"- {n}" for n in dict.fromkeys(notes)), ""]
    for title, name in figures:
        lines += [f"## {title}", "", f"![{title}]({name})", ""]
    return "\n".join(lines)
