"""Write a frame source to a folder: PNG frames, a ground-truth CSV and a scene description.

PNG (lossless, deterministic) so the same seed gives byte-identical files; the CSV is MOT-like
(`frame,id,x,y,w,h,...`) so the prediction benchmark and other tools read it as is.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import cv2

from pipeline.errors import SourceError
from pipeline.types import Frame
from replay.output_files import write_bytes, write_text

TRUTH_COLUMNS = (
    "frame", "id", "x", "y", "w", "h", "time_s", "vx_px_s", "vy_px_s",
    "east_m", "north_m", "ve_m_s", "vn_m_s", "in_frame", "occluded",
)  # fmt: skip


def write_frame_dir(frames: Iterable[Frame], out: Path, meta: Mapping[str, Any]) -> int:
    """Write every frame and its truth under `out`; return the number of frames written."""
    img_dir = out / "frames"
    try:
        img_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SourceError(f"cannot create output folder {out}: {exc.strerror}") from exc
    count = 0
    georefs = []
    truth = io.StringIO()
    writer = csv.writer(truth, lineterminator="\n")
    writer.writerow(TRUTH_COLUMNS)
    for frame in frames:
        ok, png = cv2.imencode(".png", frame.image)
        if not ok:
            raise SourceError(f"frame {frame.index} does not encode as PNG")
        write_bytes(img_dir / f"{frame.index:06d}.png", png.tobytes())
        georefs.append(frame.georef.as_list())
        for t in frame.truth or ():
            motion = (*t.velocity_px, *t.position_m, *t.velocity_m)
            writer.writerow(
                [
                    frame.index,
                    t.target_id,
                    *(f"{v:.3f}" for v in t.box.as_tuple()),
                    f"{frame.timestamp:.6f}",
                    *(f"{v:.4f}" for v in motion),
                    int(t.in_frame),
                    f"{t.occluded:.3f}",
                ]
            )
        count += 1
    scene = {**meta, "frames": count, "pixel_to_ground": georefs[0] if georefs else None}
    if len({json.dumps(g) for g in georefs}) > 1:  # a drifting camera: one homography per frame
        scene["pixel_to_ground_per_frame"] = georefs
    write_text(out / "truth.csv", truth.getvalue())
    write_text(out / "scene.json", json.dumps(scene, indent=1, sort_keys=True) + "\n")
    return count
