"""PNG figures of missions: drone paths and target tracks over the scene, as in the paper."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # the object API: no pyplot state, no GUI backend

from pipeline.types import Frame
from replay.output_files import replacing

_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange")


def plot_paths(
    out: str | Path,
    background: Frame,
    drone_paths: Mapping[str, Sequence[tuple[float, float, float]]],
    target_tracks: Mapping[int, np.ndarray],
    title: str,
    order_notes: Mapping[str, str] | None = None,
) -> None:
    """Drone paths (t, east, north) and target tracks (N x 2 ground metres) over the first frame.

    Everything is mapped to the image through the frame's georeference, so the figure reads like
    the paper's Fig. 4 and 5: the video with the flights drawn on it.
    """
    geo = background.georef
    fig = Figure(figsize=(8, 6), dpi=110)
    ax = fig.subplots()
    ax.imshow(background.image[..., ::-1], alpha=0.55)
    for k, (target_id, track) in enumerate(sorted(target_tracks.items())):
        px = geo.to_pixel(np.asarray(track))
        label = "targets" if k == 0 else None
        ax.plot(px[:, 0], px[:, 1], color="black", lw=1.2, ls="--", label=label)
        ax.plot(*px[0], "o", color="black", ms=4)
        ax.annotate(f"T{target_id}", px[0], xytext=(4, -4), textcoords="offset points", fontsize=8)
    for k, (name, path) in enumerate(drone_paths.items()):
        pts = geo.to_pixel(np.array([(x, y) for _, x, y in path]))
        note = f" ({order_notes[name]})" if order_notes and name in order_notes else ""
        colour = _COLOURS[k % len(_COLOURS)]
        ax.plot(pts[:, 0], pts[:, 1], color=colour, lw=1.8, label=f"{name}{note}")
    home = geo.to_pixel(np.zeros(2))
    ax.plot(*home, "^", color="white", mec="black", ms=10, label="home")
    h, w = background.image.shape[:2]
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_title(title, fontsize=10)
    ax.legend(loc="lower right", fontsize=8, framealpha=0.85)
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")
    fig.tight_layout()
    with replacing(out) as temp:
        fig.savefig(temp)
