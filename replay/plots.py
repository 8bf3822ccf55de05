"""Figures of missions a researcher can put in a paper: ground metres, the paper's layouts.

`plot_mission` is the paper's Fig. 4 layout (one view of the whole flight: every target's track,
every drone's path, where each drone aimed first and where it caught each target);
`plot_order_panels` is Fig. 5's (the scene at a few moments, each drone's planned visiting order
written under it, so a change of order can be seen where it happened); `plot_tracking_error` is
the tracker's centre error over time. Axes are east and north metres around home with equal
scale; each target has its console colour (`replay.palette`) and its console id (1-based); a
drone's tour position is written `#k`, never a bare number, so it cannot be read as an id; the
legend explains every mark, and the limits take in every drawn point (nothing clipped).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import patheffects
from matplotlib.figure import Figure  # the object API: no pyplot state, no GUI backend
from matplotlib.lines import Line2D
from PIL import Image

from pipeline.stability import order_words
from pipeline.types import Frame
from replay.output_files import replacing
from replay.palette import target_colour_unit

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from pipeline.mission import MissionResult

# Drones in black and grey, apart from every target colour: the first is the paper's
# experimental drone (predicted intercepts), the second its comparison drone.
DRONE_STYLES = (("black", "-"), ("0.45", "--"), ("tab:brown", "-."), ("tab:olive", ":"))
DPI = 120
# A thin dark edge under each target line: the console's colours are made for a dark screen and
# some (yellow, light green) fade on light terrain without one.
OUTLINE = [patheffects.Stroke(linewidth=2.6, foreground="black", alpha=0.55), patheffects.Normal()]


@dataclass(frozen=True)
class Flight:
    """One drone's mission, as a figure needs it (see `pipeline.mission.MissionResult`)."""

    name: str
    path: np.ndarray  # (N, 3): time s, east m, north m
    catches: Mapping[int, tuple[float, float, float]] = field(default_factory=dict)
    first_intercepts: Mapping[int, tuple[float, float]] = field(default_factory=dict)
    orders: Sequence[tuple[float, tuple[int, ...]]] = ()  # (time, planned order) as it changed
    note: str = ""  # e.g. its mission time, after its name in the legend

    @classmethod
    def of(
        cls,
        name: str,
        result: MissionResult,
        frame_times: Sequence[float] | np.ndarray | None = None,
        note: str = "",
    ) -> Flight:
        """A drone's flight from its mission; `frame_times[i]` is frame i's time (the order
        changes are kept by frame), without them the orders are left out."""
        orders = (
            [(float(frame_times[f]), order) for f, order in result.order_changes]
            if frame_times is not None
            else []
        )
        path = np.array(result.path, dtype=float).reshape(-1, 3)
        return cls(name, path, result.catches, result.first_intercepts, orders, note)

    def order_at(self, t: float) -> tuple[int, ...]:
        """The order it was flying at time `t` (empty before its first plan)."""
        now = [order for when, order in self.orders if when <= t + 1e-9]
        return now[-1] if now else ()

    def visit_rank(self) -> dict[int, int]:
        """Target id -> its place in the order it was actually visited (1 = first)."""
        ranked = sorted(self.catches.items(), key=lambda kv: kv[1][0])
        return {tid: k for k, (tid, _) in enumerate(ranked, 1)}


Tracks = Mapping[int, np.ndarray]  # target id -> (N, 3): time s, east m, north m


def plot_mission(
    out: str | Path,
    tracks: Tracks,
    flights: Sequence[Flight],
    title: str,
    background: Frame | None = None,
) -> None:
    """The paper's Fig. 4 layout: the whole flight of every drone over every target's track."""
    _save(mission_figure(tracks, flights, title, background), out)


def mission_figure(
    tracks: Tracks, flights: Sequence[Flight], title: str, background: Frame | None = None
) -> Figure:
    """The figure `plot_mission` saves."""
    fig = Figure(figsize=(8.0, 6.4), dpi=DPI)
    ax = fig.subplots()
    points = _extent_points(tracks, flights)
    _background(ax, background, points)
    for tid, track in sorted(tracks.items()):
        _track(ax, tid, track[:, 1:])
    for k, flight in enumerate(flights):
        style = DRONE_STYLES[k % len(DRONE_STYLES)]
        _flight(ax, flight, style, flight.visit_rank(), label_dy=-11 if k % 2 == 0 else 5)
    ax.plot(0.0, 0.0, "^", color="white", mec="black", ms=10, zorder=6)
    _frame_axes(ax, points, title)
    ax.legend(
        handles=_legend(tracks, flights, intercepts=any(f.first_intercepts for f in flights)),
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
        framealpha=0.9,
    )
    return fig


def plot_order_panels(
    out: str | Path,
    tracks: Tracks,
    flights: Sequence[Flight],
    times: Sequence[float],
    title: str,
) -> None:
    """The paper's Fig. 5 layout: one panel per moment in `times`, each drone's order beneath.

    A panel shows the tracks and paths up to its moment, each target where it is then (its id in
    its colour) and, under the panel, the order each drone was flying then, as target ids.
    """
    _save(order_panels_figure(tracks, flights, times, title), out)


def order_panels_figure(
    tracks: Tracks, flights: Sequence[Flight], times: Sequence[float], title: str
) -> Figure:
    """The figure `plot_order_panels` saves."""
    n = max(1, len(times))
    points = _extent_points(tracks, flights)
    span = np.ptp(points, axis=0) + 1e-9
    height = 3.4 * min(1.5, span[1] / span[0]) + 1.7
    fig = Figure(figsize=(3.4 * n + 0.6, height), dpi=DPI, layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, n, sharex=True, sharey=True))
    for ax, t in zip(axes, times, strict=False):
        for tid, track in sorted(tracks.items()):
            seen = track[track[:, 0] <= t + 1e-9]
            if len(seen):
                _track(ax, tid, seen[:, 1:], now=True)
        lines = []
        for k, flight in enumerate(flights):
            colour, style = DRONE_STYLES[k % len(DRONE_STYLES)]
            flown = flight.path[flight.path[:, 0] <= t + 1e-9]
            if len(flown):
                ax.plot(flown[:, 1], flown[:, 2], color=colour, ls=style, lw=1.5)
                ax.plot(*flown[-1, 1:], "s", color=colour, ms=5, zorder=7)
            for tid, (_, e, n_) in flight.catches.items():
                if tid in _caught_by(flight, t):
                    ax.plot(e, n_, "X", color=target_colour_unit(tid), mec=colour, ms=8, zorder=7)
            order = [i for i in flight.order_at(t) if i not in _caught_by(flight, t)]
            text = order_words(order) if order else "(none left)"
            lines.append(f"{flight.name.split(' ')[0]}: {text}")
        ax.plot(0.0, 0.0, "^", color="white", mec="black", ms=8, zorder=6)
        _frame_axes(ax, points, f"t = {t:.1f} s", fontsize=9)
        # the orders as the x label: the layout then makes room for them under the panel
        ax.set_xlabel("east (m)\n\n" + "\n".join(lines), loc="left", fontsize=7.5,
                      family="monospace")  # fmt: skip
    for ax in axes[1:]:
        ax.set_ylabel("")
    handles = [Line2D([], [], color=c, ls=s, label=f.name) for f, (c, s) in zip(
        flights, DRONE_STYLES, strict=False)]  # fmt: skip
    handles += [
        Line2D([], [], color="0.3", marker="o", ls="", ms=6, label="target now (its id)"),
        Line2D([], [], color="black", marker="s", ls="", ms=5, label="drone now"),
        Line2D([], [], color="0.3", marker="X", ls="", ms=8, label="caught by then"),
        Line2D([], [], color="white", mec="black", marker="^", ls="", ms=8, label="home"),
    ]
    fig.suptitle(title + "; under each panel: each drone's order then (target ids, next first)",
                 fontsize=10)  # fmt: skip
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=7.5,
               frameon=False)  # fmt: skip
    return fig


def plot_tracking_error(
    out: str | Path, errors: Mapping[int, Sequence[tuple[float, float]]], threshold_px: float = 20.0
) -> None:
    """Each target's tracker centre error against ground truth over time, in its colour.

    The y axis fits the data; the OTB threshold line is drawn only where it lies within twice the
    largest error (else it would squash the data to the bottom), and the title says the largest
    error against it either way.
    """
    _save(tracking_error_figure(errors, threshold_px), out)


def tracking_error_figure(
    errors: Mapping[int, Sequence[tuple[float, float]]], threshold_px: float = 20.0
) -> Figure:
    """The figure `plot_tracking_error` saves."""
    fig = Figure(figsize=(8.6, 3.8), dpi=DPI)
    ax = fig.subplots()
    peak = 0.0
    for tid, series in sorted(errors.items()):
        t, err = np.asarray(series, dtype=float).T
        peak = max(peak, float(np.nanmax(err)) if err.size else 0.0)
        ax.plot(t, err, lw=1.2, color=target_colour_unit(tid), label=f"target {tid}")
    if threshold_px <= 2.0 * peak:
        ax.axhline(threshold_px, color="black", ls="--", lw=0.8, label=f"{threshold_px:g} px")
    ax.set_ylim(0.0, max(peak, threshold_px if threshold_px <= 2.0 * peak else 0.0) * 1.1 or 1.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("centre error (px)")
    ax.set_title(
        f"Tracker box centre against ground truth: largest {peak:.1f} px "
        f"(precision threshold {threshold_px:g} px)",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


# -- marks --------------------------------------------------------------------------------------


def _track(ax: Axes, tid: int, en: np.ndarray, *, now: bool = False) -> None:
    """A target's track in its colour: start circle, id beside it, arrow at its end (or 'now')."""
    colour = target_colour_unit(tid)
    ax.plot(en[:, 0], en[:, 1], color=colour, lw=1.6, zorder=3, path_effects=OUTLINE)
    if now:
        ax.plot(*en[-1], "o", color=colour, mec="black", ms=6, zorder=5)
        ax.annotate(str(tid), en[-1], xytext=(4, 3), textcoords="offset points", fontsize=8,
                    color="black", weight="bold", zorder=8)  # fmt: skip
        return
    ax.plot(*en[0], "o", color=colour, mec="black", ms=6, zorder=5)
    ax.annotate(str(tid), en[0], xytext=(-4, 4), textcoords="offset points", fontsize=8,
                ha="right", color="black", weight="bold", zorder=8)  # fmt: skip
    if len(en) > 1:
        ax.annotate("", en[-1], xytext=en[max(0, len(en) - 3)], zorder=4,
                    arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.2})  # fmt: skip


def _flight(
    ax: Axes, flight: Flight, style: tuple[str, str], ranks: Mapping[int, int], label_dy: float
) -> None:
    """A drone's path, its first planned intercepts and its catches labelled #k (below the
    catch for the first drone, above for the second, so two drones' labels do not overlap)."""
    colour, ls = style
    ax.plot(flight.path[:, 1], flight.path[:, 2], color=colour, ls=ls, lw=1.8, zorder=4)
    for tid, (e, n) in flight.first_intercepts.items():
        ax.plot(e, n, "D", mfc="none", mec=colour, mew=1.4, ms=7, zorder=6)
        ax.plot(e, n, ".", color=target_colour_unit(tid), ms=4, zorder=6)
    for tid, (_, e, n) in flight.catches.items():
        ax.plot(e, n, "X", color=target_colour_unit(tid), mec=colour, mew=1.0, ms=10, zorder=7)
        ax.annotate(f"#{ranks[tid]}", (e, n), xytext=(6, label_dy), textcoords="offset points",
                    fontsize=8, color=colour, style="italic", zorder=8)  # fmt: skip


def _legend(tracks: Tracks, flights: Sequence[Flight], *, intercepts: bool) -> list[Line2D]:
    handles = [
        Line2D([], [], color=target_colour_unit(tid), lw=2, label=f"target {tid}")
        for tid in sorted(tracks)
    ]
    for flight, (colour, ls) in zip(flights, DRONE_STYLES, strict=False):
        note = f" ({flight.note})" if flight.note else ""
        handles.append(Line2D([], [], color=colour, ls=ls, lw=2, label=f"{flight.name}{note}"))
    grey = "0.3"
    handles += [
        Line2D([], [], color=grey, marker="o", mec="black", ls="", ms=6,
               label="target start (its id)"),
        Line2D([], [], color=grey, marker="X", ls="", ms=9,
               label="caught: #k = k-th visit of that drone"),
    ]  # fmt: skip
    if intercepts:
        handles.append(Line2D([], [], color=grey, marker="D", mfc="none", ls="", ms=7,
                              label="first planned intercept"))  # fmt: skip
    handles.append(Line2D([], [], color="white", mec="black", marker="^", ls="", ms=9,
                          label="home (drone start)"))  # fmt: skip
    return handles


def _caught_by(flight: Flight, t: float) -> set[int]:
    return {tid for tid, (when, _, _) in flight.catches.items() if when <= t + 1e-9}


# -- axes ---------------------------------------------------------------------------------------


def _extent_points(tracks: Tracks, flights: Sequence[Flight]) -> np.ndarray:
    """Every point a figure draws (m), so the limits take them all in."""
    parts = [np.zeros((1, 2))]
    parts += [np.asarray(track)[:, 1:] for track in tracks.values() if len(track)]
    for f in flights:
        parts.append(np.asarray(f.path)[:, 1:] if len(f.path) else np.zeros((0, 2)))
        parts += [np.array([v]) for v in f.first_intercepts.values()]
    return np.concatenate(parts)


def _frame_axes(ax: Axes, points: np.ndarray, title: str, fontsize: float = 10) -> None:
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 0.06 * max(float((hi - lo).max()), 10.0)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title, fontsize=fontsize)
    ax.grid(alpha=0.25)


def _background(ax: Axes, frame: Frame | None, points: np.ndarray) -> None:
    """The first frame under the figure when its georeference is a north-up overhead view."""
    if frame is None:
        return
    h, w = frame.image.shape[:2]
    corners = frame.georef.to_ground(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]))
    (e0, n0), (e1, _), (_, n1) = corners[0], corners[1], corners[2]
    axis_aligned = np.allclose(corners[3], (e0, n1), atol=1e-6) and np.isclose(corners[1][1], n0)
    if not axis_aligned:
        return  # a tilted or rotated view: the tracks alone, not a misplaced picture
    ax.imshow(frame.image[..., ::-1], extent=(e0, e1, n1, n0), alpha=0.45, zorder=0,
              interpolation="bilinear")  # fmt: skip


def _save(fig: Figure, out: str | Path) -> None:
    """PNG with a 256-colour palette: line figures look the same at a third of the bytes."""
    buffer = io.BytesIO()
    fig.savefig(buffer, bbox_inches="tight", pad_inches=0.15, format="png")
    buffer.seek(0)
    image = Image.open(buffer).convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT)
    with replacing(out) as temp:
        image.save(temp, format="PNG", optimize=True)
