"""Many recordings replayed as one batch: a report per recording and one table over them all.

Each recording is one batch unit (`replay_unit`): the same headless replay as `uavgcs replay`
(`gcs.replay_run.run_replay`), its report (`report.md` and plots) and summary JSON written into
the recording's own folder under the output folder, and the summary returned to the batch. The
units run wherever the batch runs them (`gcs.batch`); the table is made here from their results.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs.batch.runner import BatchReport, Unit
from pipeline.engine_config import EngineConfig
from pipeline.types import HomePoint

SUMMARY_COLUMNS = (
    "recording", "frames", "visited", "mission s", "distance m", "replans", "precision@20",
    "AUC", "ended by", "notes",
)  # fmt: skip
SUMMARY_MEANINGS = {
    "recording": "the file replayed; its report is in the folder of that name",
    "frames": "frames the engine went through",
    "visited": "targets visited of those marked on the first frame",
    "mission s": "from the start of the mission to the drone home again (- : it did not get home)",
    "distance m": "the drone's path, in ground metres",
    "replans": "times the tour was planned again",
    "precision@20 / AUC": "with ground truth: share of frames whose box centre is within 20 px "
    "of the truth's, and the area under the success curve (21 IoU thresholds)",
    "ended by": "what ended the replay (complete, the recording's end, ...)",
    "notes": "damage found in the recording, or why a row has no figures",
}


@dataclass(frozen=True)
class ReplaySettings:
    """What every recording of the batch is replayed with (the `uavgcs replay` options)."""

    config: EngineConfig
    observer: str = "tracker"  # --observer: "tracker" (KCF) or "truth"
    topic: str | None = None
    max_frames: int | None = None
    metres_per_pixel: float | None = None
    home: HomePoint | None = None


def report_folders(recordings: Sequence[Path], out: Path) -> list[Path]:
    """One folder per recording under `out`, named by its file name (`-2`, `-3` where two
    recordings share a name), in the order given."""
    folders, used = [], set()
    for path in recordings:
        name, k = path.stem, 1
        while name in used:
            k += 1
            name = f"{path.stem}-{k}"
        used.add(name)
        folders.append(out / name)
    return folders


def replay_units(recordings: Sequence[Path], out: Path, settings: ReplaySettings) -> list[Unit]:
    return [
        Unit(str(path), replay_unit, (path, folder, settings))
        for path, folder in zip(recordings, report_folders(recordings, out), strict=True)
    ]


def replay_unit(recording: Path, folder: Path, settings: ReplaySettings) -> dict[str, Any]:
    """Replay one recording; write its report and summary.json into `folder`; return the summary."""
    from gcs.bench.report import write_json
    from gcs.replay_report import write_report
    from gcs.replay_run import run_replay
    from replay.mcap_source import McapFrameSource

    source = McapFrameSource(
        recording,
        topic=settings.topic,
        metres_per_pixel=settings.metres_per_pixel,
        home=settings.home,
    )
    outcome = run_replay(
        source,
        settings.config,
        observer=settings.observer,
        max_frames=settings.max_frames,
    )
    report = write_report(folder, outcome)
    summary = {**outcome.summary, "damaged": outcome.damaged, "report": str(report)}
    write_json(folder / "summary.json", summary)
    return summary


def summary_rows(report: BatchReport, names: Mapping[str, str]) -> list[list[Any]]:
    """A row per recording, in the order given: its figures, or why it has none."""
    rows = []
    for outcome in report.outcomes:
        name = names[outcome.key]
        s = outcome.result
        if s is None:
            rows.append([name, *[None] * (len(SUMMARY_COLUMNS) - 2), f"failed: {outcome.error}"])
            continue
        notes = "damaged: " + str(s["damage"] or "corrupt chunks") if s["damaged"] else ""
        rows.append(
            [
                name,
                s["frames"],
                f"{s['targets_visited']}/{s['targets_total']}",
                s["mission_time_s"],
                s["distance_m"],
                s["replans"],
                s.get("precision20"),
                s.get("success_auc"),
                s["ended_by"],
                notes,
            ]
        )
    return rows


def summary_markdown(title: str, rows: Sequence[Sequence[Any]]) -> str:
    """The summary table as Markdown (`summary.md` in the output folder)."""
    from gcs.bench.report import table_cells

    lines = [f"# {title}", "", "| " + " | ".join(SUMMARY_COLUMNS) + " |"]
    lines.append("|" + "---|" * len(SUMMARY_COLUMNS))
    lines += ["| " + " | ".join(row) + " |" for row in table_cells(len(SUMMARY_COLUMNS), rows)]
    lines += ["", *(f"- **{col}**: {meaning}" for col, meaning in SUMMARY_MEANINGS.items())]
    return "\n".join(lines) + "\n"
