"""`uavgcs bench prediction`: Kalman prediction error on real trajectories against two baselines.

Box centres of MOT-format ground truth are fed frame by frame (time in frames, distances in
pixels). After each fix at frame t, and for every horizon h, each predictor guesses the centre at
t + h: the Kalman filter, the last-seen position, and a naive velocity from the fixes at t - 5 and
t. All are scored on the same (target, t, h) samples: those where the target is annotated at
t - 5, t and t + h.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from gcs.bench.reference import MOT, present
from gcs.bench.report import print_table, write_json
from gcs.cli.bench_options import PIXEL_ACCEL_STD, PIXEL_MEAS_STD
from pipeline.prediction import PredictorConfig, TargetPredictor
from replay.mot import MotTrack, read_mot

HORIZONS = (5, 10, 20, 30)
TWO_POINT_GAP = 5  # frames between the naive predictor's two measurements
METHODS = ("kalman", "last_seen", "two_point")
EXTRA = "kalman_cv"  # the single constant-velocity filter, to show what the IMM adds
# Pixel-and-frame tuning for drone video of pedestrians, bikes and cars (1920x1080): boxes are
# integer-valued, hence about a pixel of centre noise; a calm mode (0.2 px/frame^2) and a
# manoeuvring one (1.2 px/frame^2) mixed by the IMM. The single filter's 0.4 is its best compromise.
PIXEL_CONFIG = PredictorConfig(
    accel_std=PIXEL_ACCEL_STD, meas_std=PIXEL_MEAS_STD, init_speed_std=30.0, stale_after_s=1e9,
    gate=25.0,
    imm_accel_stds=(0.2, 1.2), imm_stay=0.9,
)  # fmt: skip


def track_errors(track: MotTrack, config: PredictorConfig) -> dict[int, dict[str, list[float]]]:
    """Prediction errors in pixels, by horizon and method, along one track."""
    frames, z = track.frames, track.centers
    index = {int(f): i for i, f in enumerate(frames)}
    names = (*METHODS, EXTRA)
    out: dict[int, dict[str, list[float]]] = {h: {m: [] for m in names} for h in HORIZONS}
    kf = TargetPredictor(config, float(frames[0]), z[0])
    cv = TargetPredictor(replace(config, imm_accel_stds=()), float(frames[0]), z[0])
    for f in range(int(frames[0]), int(frames[-1]) + 1):
        i = index.get(f)
        if i is None:
            kf.coast(float(f))
            cv.coast(float(f))
            continue
        if i > 0:
            kf.update(float(f), z[i])
            cv.update(float(f), z[i])
        j = index.get(f - TWO_POINT_GAP)
        if j is None:
            continue
        velocity = (z[i] - z[j]) / TWO_POINT_GAP
        for h in HORIZONS:
            k = index.get(f + h)
            if k is None:
                continue
            truth = z[k]
            guesses = {
                "kalman": kf.predict(float(f + h)).position,
                "last_seen": z[i],
                "two_point": z[i] + velocity * h,
                EXTRA: cv.predict(float(f + h)).position,
            }
            for m, g in guesses.items():
                out[h][m].append(float(np.hypot(*(g - truth))))
    return out


def evaluate(paths: list[Path], config: PredictorConfig) -> dict[str, dict[str, dict[str, float]]]:
    """{"<horizon>": {method: {"mean", "p90", "samples"}}} over every track of every file."""
    names = (*METHODS, EXTRA)
    pooled: dict[int, dict[str, list[float]]] = {h: {m: [] for m in names} for h in HORIZONS}
    for path in paths:
        for track in read_mot(path).values():
            for h, by_method in track_errors(track, config).items():
                for m, errs in by_method.items():
                    pooled[h][m].extend(errs)
    figures: dict[str, dict[str, dict[str, float]]] = {}
    for h in HORIZONS:
        figures[str(h)] = {}
        for m in names:
            e = np.asarray(pooled[h][m])
            figures[str(h)][m] = {
                "mean": float(e.mean()) if e.size else float("nan"),
                "p90": float(np.percentile(e, 90)) if e.size else float("nan"),
                "samples": int(e.size),
            }
    return figures


def run(args: argparse.Namespace) -> int:
    paths = args.mot
    if not paths:
        if not present([MOT], "bench prediction", "--mot FILE..."):
            return 0
        paths = sorted(MOT.glob("*.txt"))
    config = replace(PIXEL_CONFIG, accel_std=args.accel_std, meas_std=args.meas_std)
    figures = evaluate(list(paths), config)
    rows = []
    for h, by_method in figures.items():
        k = by_method["kalman"]
        rows.append(
            [h, k["samples"]]
            + [by_method[m][s] for m in METHODS for s in ("mean", "p90")]
            + [by_method[EXTRA]["mean"]]
            + [all(k["mean"] < by_method[m]["mean"] for m in METHODS[1:])]
        )
    print_table(
        f"Prediction error, pixels ({', '.join(p.name for p in paths)})",
        ["horizon (frames)", "samples", "kalman mean", "kalman p90", "last-seen mean",
         "last-seen p90", "two-point mean", "two-point p90", "single CV mean", "kalman best"],
        rows,
        explain={
            "horizon (frames)": "how far ahead each position is predicted",
            "samples": "predictions scored at that horizon, over every track",
            "kalman mean / kalman p90": "the IMM Kalman filter's error (mean, 90th percentile), px",
            "last-seen mean / last-seen p90": "error of saying the target stays where last seen",
            "two-point mean / two-point p90": f"error of a straight line through two "
            f"measurements {TWO_POINT_GAP} frames apart",
            "single CV mean": "one constant-velocity Kalman filter, to show what the IMM adds",
            "kalman best": "True when the Kalman mean is below both baselines'",
        },
    )  # fmt: skip
    write_json(
        args.json,
        {h: {m: {"mean": by[m]["mean"], "p90": by[m]["p90"]} for m in METHODS}
         for h, by in figures.items()},
    )  # fmt: skip
    return 0
