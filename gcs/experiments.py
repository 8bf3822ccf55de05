"""The paper's experiments as functions: the same scene flown by drones that plan differently.

Each run is a full mission through the engine and the kinematic drone, on the real tracker unless
`truth=True` feeds ground truth instead (to separate tracking error from planning error). Scenes
are the seeded synthetic ones (`monte_carlo`) or windows of recorded trajectories
(`fly_window`, one pure, picklable call per window, so a cluster can map it).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from gcs.batch.runner import Unit
from pipeline.engine import MissionEngine, MissionSummary
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError
from pipeline.forecast import ClairvoyantForecast
from pipeline.mission import MissionResult, StepHook, run_mission
from pipeline.observe import Observer, TrackerObserver, TrackerPass, TruthObserver
from pipeline.stability import Stability
from pipeline.types import Frame
from pipeline.vehicle import KinematicLimits, KinematicVehicle
from replay.scenario import ScenarioSpec
from replay.synthetic import SyntheticScene
from replay.tracks import RecordedScene, Recording, TrackFormat, Window, read_recording

FrameHook = Callable[[int], None]

# Who flies: how each drone plans, and what it observes.
METHODS: dict[str, dict] = {
    "predictive": {"use_velocity": True, "planner": "aco"},  # the paper's experimental drone
    "current_position": {"use_velocity": False, "planner": "aco"},  # its comparison drone
    "greedy": {"use_velocity": True, "planner": "greedy"},  # nearest intercept next
    # An upper bound, not a drone that could fly: it knows every target's true future trajectory
    # and plans on it exactly (Held-Karp).
    "oracle": {"use_velocity": True, "planner": "exact", "truth": True, "clairvoyant": True},
}


class Scene(Protocol):
    """What a mission flies over: a synthetic scene, or a window of a recording (truth only)."""

    times: np.ndarray

    def __iter__(self) -> Iterator[Frame]: ...

    def trajectories(self) -> np.ndarray: ...

    def truth_frames(self) -> Iterator[Frame]: ...


def fly(
    scene: Scene,
    config: EngineConfig,
    truth: bool = False,
    clairvoyant: bool = False,
    on_step: StepHook | None = None,
    tracker: TrackerPass | None = None,
) -> MissionResult:
    """One mission over the scene, targets marked from its first frame's ground truth.

    `clairvoyant` plans on the scene's true future instead of the Kalman forecast (needs `truth`,
    which binds each target to the scene's id for it); `on_step` sees every step (a recorder);
    `tracker` is a tracker pass over this scene shared with other drones (`TrackerPass`).
    """
    forecast = ClairvoyantForecast(scene.times, scene.trajectories()) if clairvoyant else None
    if truth:
        observer: Observer = TruthObserver()
    else:
        observer = tracker.observer() if tracker is not None else TrackerObserver()
    engine = MissionEngine(config, observer=observer, forecast=forecast)
    limits = KinematicLimits(max_speed=config.drone_speed)
    # ground truth needs no pixels, and a shared pass renders the ones it tracks itself
    frames = scene.truth_frames() if truth or tracker is not None else iter(scene)
    return run_mission(frames, engine, KinematicVehicle(limits), on_step=on_step)


def fly_method(
    scene: Scene,
    method: str,
    base: EngineConfig,
    truth: bool,
    on_frame: FrameHook | None = None,
    tracker: TrackerPass | None = None,
) -> MissionResult:
    settings = dict(METHODS[method])
    observe_truth = settings.pop("truth", False) or truth
    clairvoyant = settings.pop("clairvoyant", False)
    config = base.replace(**settings)
    step = (lambda frame, _snap: on_frame(frame.index)) if on_frame else None
    return fly(scene, config, observe_truth, clairvoyant, on_step=step, tracker=tracker)


# The colony's iteration budget in experiments, in place of the live wall-clock budget: the same
# scene then gets the same plans in any process and under any load, so a run on a cluster gives
# the serial run's figures to the bit. 10 is the most iterations a re-plan of 12 targets ran
# within the live 0.05 s here (82 re-plans, 2 scenes; most stop at the stall limit after 1-2).
# At up to `exact_max` (9) targets the planner is exact and no budget applies.
EXPERIMENT_PLANNER_ITERATIONS = 10


def paper_config(spec: ScenarioSpec, settings: EngineConfig | None = None) -> EngineConfig:
    """Mission settings of the paper's experiments: the scenario's drone speed, headless start,
    and an iteration budget for the planner unless the settings give one."""
    base = settings or EngineConfig()
    return base.replace(
        drone_speed=spec.drone_speed_m_s,
        auto_start=True,
        planner_iterations=base.planner_iterations or EXPERIMENT_PLANNER_ITERATIONS,
    )


@dataclass(frozen=True)
class Reach:
    """How one drone did against the first target it reached."""

    time_s: float | None  # mission time when it captured the target
    path_m: float | None  # distance flown until then


def reach(result: MissionResult) -> Reach:
    if not result.summary.visits:
        return Reach(None, None)
    t_visit = result.summary.visits[0][1] + result.path[0][0]
    pts = np.array([(x, y) for t, x, y in result.path if t <= t_visit + 1e-9])
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum()) if len(pts) > 1 else 0.0
    return Reach(result.summary.visits[0][1], length)


def compare(
    scene_factory: Callable[[], SyntheticScene],
    base: EngineConfig,
    truth: bool,
    methods: Sequence[str] = ("predictive", "current_position"),
    on_frame: Callable[[str, int], None] | None = None,
) -> dict[str, MissionResult]:
    """Fly a fresh copy of the same seeded scene once per method; `on_frame(method, index)`
    after every frame of each."""
    return {
        m: fly_method(
            scene_factory(), m, base, truth,
            on_frame=functools.partial(on_frame, m) if on_frame else None,
        )
        for m in methods
    }  # fmt: skip


@dataclass(frozen=True)
class MethodStats:
    mean_s: float
    median_s: float
    p95_s: float
    visited_share: float
    completed: int
    scenes: int
    flip_flops_per_mission: float = math.nan
    order_changes_per_min: float = math.nan

    @classmethod
    def of(cls, results: Sequence[MissionSummary | Run]) -> MethodStats:
        times = np.array([r.mission_time_s for r in results if r.completed])
        total = sum(r.targets_total for r in results)
        visited = sum(r.targets_visited for r in results)
        flips = float(np.mean([r.stability.flip_flops for r in results])) if results else math.nan
        span = sum(r.stability.seconds for r in results)
        rate = 60.0 * sum(r.stability.changes for r in results) / span if span else math.nan
        if times.size == 0:
            nan = math.nan
            return cls(nan, nan, nan, visited / max(total, 1), 0, len(results), flips, rate)
        return cls(
            mean_s=float(times.mean()),
            median_s=float(np.median(times)),
            p95_s=float(np.percentile(times, 95)),
            visited_share=visited / max(total, 1),
            completed=int(times.size),
            scenes=len(results),
            flip_flops_per_mission=flips,
            order_changes_per_min=rate,
        )


@dataclass(frozen=True)
class OracleGap:
    """How far the predictive drone's mean mission time is from the oracle's, or why that is not
    defined (`gap` None): a share of the oracle's mean, which must be a positive time."""

    gap: float | None  # predictive mean / oracle mean - 1
    why_not: str = ""

    def text(self) -> str:
        if self.gap is None:
            return f"predictive's gap from the oracle is not defined: {self.why_not}"
        return f"predictive's mean mission time is {100 * self.gap:+.1f} % from the oracle's"


def oracle_gap(stats: Mapping[str, MethodStats]) -> OracleGap | None:
    """The predictive drone's gap from the oracle (None: one of them was not flown). A window
    whose every oracle mission took 0 s (the targets caught where the drone stood, at home)
    has no gap to speak of: it is said so, not divided by."""
    if "predictive" not in stats or "oracle" not in stats:
        return None
    pred, oracle = stats["predictive"].mean_s, stats["oracle"].mean_s
    if math.isnan(oracle):
        return OracleGap(None, "the oracle completed no mission")
    if math.isnan(pred):
        return OracleGap(None, "the predictive drone completed no mission")
    if oracle <= 0.0:
        return OracleGap(None, "every oracle mission took 0 s (all targets caught at home)")
    return OracleGap(pred / oracle - 1.0)


def mission_time_or_inf(s: MissionSummary | Run) -> float:
    return s.mission_time_s if s.completed and s.mission_time_s is not None else math.inf


def win_rate(runs: Mapping[str, Sequence[MissionSummary | Run]]) -> float:
    """Share of scenes where the predictive drone is home sooner than the comparison drone (a
    mission that did not complete counts as never)."""
    if "predictive" not in runs or "current_position" not in runs:
        return math.nan
    pairs = zip(runs["predictive"], runs["current_position"], strict=True)
    wins = [mission_time_or_inf(p) < mission_time_or_inf(c) for p, c in pairs]
    return float(np.mean(wins)) if wins else math.nan


@dataclass(frozen=True)
class Run:
    """What the figures read of one mission, rebuilt from its batch unit's JSON result (the
    journal keeps results as JSON, so a resumed run sums the same figures)."""

    mission_time_s: float | None
    completed: bool
    targets_total: int
    targets_visited: int
    stability: Stability
    not_visited: dict[int, str]  # target id -> why not

    @classmethod
    def of(cls, result: Mapping[str, Any]) -> Run:
        return cls(
            result["mission_time_s"],
            result["completed"],
            result["targets_total"],
            result["targets_visited"],
            Stability(**result["stability"]),
            {int(k): why for k, why in result["not_visited"].items()},
        )


def fly_scene(
    spec: ScenarioSpec, seed: int, methods: Sequence[str], base: EngineConfig, truth: bool
) -> dict[str, Any]:
    """One Monte Carlo unit: the seeded scene flown by each drone, as JSON-able figures.

    The drones that observe through the tracker share one tracker pass (`TrackerPass`): the
    tracker runs over the scene once, not once a drone, with the same observations."""
    check_methods(methods)
    scene = SyntheticScene(spec, seed)
    shared = None if truth else TrackerPass(scene.frame)
    results = [fly_method(scene, m, base, truth, tracker=shared) for m in methods]
    return {"seed": seed, "runs": [_run(seed, m, r) for m, r in zip(methods, results, strict=True)]}


def check_methods(methods: Sequence[str]) -> None:
    """A ConfigError naming the first method that is not one of `METHODS`."""
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ConfigError(f"unknown method {unknown[0]!r}: choose from {', '.join(METHODS)}")


def _run(seed: int, method: str, result: MissionResult) -> dict[str, Any]:
    """One drone's figures in a Monte Carlo unit's result."""
    return {
        "seed": seed,
        "method": method,
        **result.as_dict(),
        # `completed` as the engine's summary has it, which the figures have always counted
        "completed": result.summary.completed,
        "stability": dataclasses.asdict(result.summary.stability),
    }


def monte_carlo_units(
    spec: ScenarioSpec,
    seeds: Sequence[int],
    truth: bool = False,
    methods: Sequence[str] = tuple(METHODS),
    settings: EngineConfig | None = None,
) -> list[Unit]:
    """Every method on every seeded scene, one unit a scene (`settings`: every drone's start)."""
    check_methods(methods)
    base = paper_config(spec, settings)
    return [
        Unit(f"seed {seed}", fly_scene, (spec, seed, tuple(methods), base, truth)) for seed in seeds
    ]


def monte_carlo_runs(results: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Every drone's run out of the units' results, in unit order."""
    return [run for r in results for run in r["runs"]]


def monte_carlo_figures(
    results: Iterable[Mapping[str, Any]], methods: Sequence[str] = tuple(METHODS)
) -> tuple[dict[str, MethodStats], float]:
    """Each method's stats over the units' results, and predictive's win rate over the scenes
    both it and the current-position drone flew (a failed unit leaves its scene out)."""
    by_method: dict[str, dict[int, Run]] = {m: {} for m in methods}
    for r in results:
        by_method.setdefault(r["method"], {})[r["seed"]] = Run.of(r)
    stats = {m: MethodStats.of([run for _, run in sorted(by_method[m].items())]) for m in methods}
    pred, curr = by_method.get("predictive", {}), by_method.get("current_position", {})
    both = sorted(pred.keys() & curr.keys())
    pairs = {"predictive": [pred[s] for s in both], "current_position": [curr[s] for s in both]}
    return stats, win_rate(pairs) if both else math.nan


# -- recorded trajectories -------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackSource:
    """How to read one track file (what is None is read from beside it: `read_recording`)."""

    path: str
    fmt: str | None = None
    metres_per_pixel: float | None = None
    scales: str | None = None
    fps: float | None = None
    frame_size: tuple[int, int] | None = None
    frame_base: int | None = None

    def read(self) -> Recording:
        return _recording(self)


@functools.lru_cache(maxsize=4)  # the windows of one file are flown one after another
def _recording(source: TrackSource) -> Recording:
    return read_recording(
        source.path,
        fmt=TrackFormat(source.fmt) if source.fmt else None,
        metres_per_pixel=source.metres_per_pixel,
        scales=Path(source.scales) if source.scales else None,
        fps=source.fps,
        frame_size=source.frame_size,
        frame_base=source.frame_base,
    )


@dataclass(frozen=True)
class WindowSpec:
    """One window to fly, everything it depends on: a pure, picklable unit of work."""

    source: TrackSource
    window: Window
    settings: EngineConfig = field(default_factory=EngineConfig)
    drone_speed_ratio: float = 2.0  # drone speed over the fastest chosen target's mean speed
    max_mission_s: float = 120.0  # the recording plays on past the window for at most this long
    methods: tuple[str, ...] = tuple(METHODS)


@dataclass(frozen=True)
class WindowResult:
    """Each drone's mission over one window."""

    file: str
    start_s: float
    agents: tuple[int, ...]  # the recording's ids of the targets, in truth-id order
    labels: tuple[str, ...]
    target_speeds_m_s: tuple[float, ...]  # each target's mean speed over the window
    drone_speed_m_s: float
    runs: Mapping[str, MissionSummary | Run]  # Run: rebuilt from a batch unit's JSON (`of`)

    @classmethod
    def of(cls, result: Mapping[str, Any]) -> WindowResult:
        """The window's result back from its `as_dict` (what a batch unit returns and the
        journal keeps), with each drone's figures as a `Run`."""
        return cls(
            file=result["file"],
            start_s=result["start_s"],
            agents=tuple(result["target_ids"]),
            labels=tuple(result["labels"]),
            target_speeds_m_s=tuple(result["target_speeds_m_s"]),
            drone_speed_m_s=result["drone_speed_m_s"],
            runs={m: Run.of(result[m]) for m in result if m in METHODS},
        )

    def as_dict(self) -> dict:
        return {
            "file": self.file,
            "start_s": self.start_s,
            "target_ids": list(self.agents),
            "labels": list(self.labels),
            "target_speeds_m_s": list(self.target_speeds_m_s),
            "drone_speed_m_s": self.drone_speed_m_s,
            **{
                m: {
                    "mission_time_s": s.mission_time_s if s.completed else None,
                    "completed": s.completed,
                    "visited": f"{s.targets_visited}/{s.targets_total}",
                    "targets_visited": s.targets_visited,
                    "targets_total": s.targets_total,
                    "not_visited": {str(k): v for k, v in s.not_visited.items()},
                    "order_changes": s.stability.changes,
                    "flip_flops": s.stability.flip_flops,
                    "stability": dataclasses.asdict(s.stability),
                }
                for m, s in self.runs.items()
            },
        }


def fly_window(spec: WindowSpec) -> WindowResult:
    """Fly every method over one window of a recording, on its ground truth: the drone at
    `drone_speed_ratio` x the fastest chosen target's mean speed over the window, the recording
    playing from the window's start for `max_mission_s`. Past the recording's end the camera
    sees no target (`RecordedScene`): none is visited there, but a drone that has visited them
    all still flies home, where a mission used to be cut off unfinished with the file (SDD's
    14-19 s files, MDMT's 10 s)."""
    rec, w = spec.source.read(), spec.window
    stop = w.start + round(spec.max_mission_s * rec.fps)
    speeds = tuple(rec.mean_speed(a, w.start, w.start + w.length) for a in w.agents)
    drone_speed = spec.drone_speed_ratio * max(speeds)
    base = spec.settings.replace(drone_speed=drone_speed, auto_start=True)
    runs = {
        m: fly_method(RecordedScene(rec, w.agents, w.start, stop), m, base, truth=True).summary
        for m in spec.methods
    }
    return WindowResult(
        file=Path(spec.source.path).name,
        start_s=(w.start - rec.first_frame) / rec.fps,
        agents=w.agents,
        labels=tuple(rec.tracks[a].label for a in w.agents),
        target_speeds_m_s=speeds,
        drone_speed_m_s=drone_speed,
        runs=runs,
    )


def fly_window_figures(spec: WindowSpec) -> dict[str, Any]:
    """One unit of `experiment tracks`: the window flown by every drone, as JSON-able figures."""
    return fly_window(spec).as_dict()


def tracks_units(specs: Sequence[WindowSpec]) -> list[Unit]:
    """A unit a window, named by its file and first frame (stable across runs: --resume)."""
    return [
        Unit(f"{s.source.path} frame {s.window.start}", fly_window_figures, (s,)) for s in specs
    ]


def tracks_stats(
    results: Sequence[WindowResult],
) -> tuple[dict[str, MethodStats], float]:
    """Per-method figures over the windows flown and the predictive drone's win rate."""
    methods = list(results[0].runs) if results else list(METHODS)
    runs = {m: [r.runs[m] for r in results] for m in methods}
    return {m: MethodStats.of(r) for m, r in runs.items()}, win_rate(runs)


@dataclass(frozen=True)
class EdgeStudy:
    """What recorded targets do once bound for the edge of the view, and how well each edge
    assumption forecasts them: held velocity (`forecast_in_view` off), sliding along the edge
    (`edge_turn_rate_deg_s` 0) or turning back in (the synthetic scenes' default)."""

    file: str
    moments: int  # times a target was bound for the edge zone within `ahead_s`
    left: dict[float, int]  # horizon -> how many had left the view by then
    errors: dict[str, dict[float, float]]  # forecast -> horizon -> median error of the rest, m


def edge_study(
    rec: Recording,
    *,
    horizons: Sequence[float] = (2.0, 5.0),
    ahead_s: float = 2.0,
    settings: EngineConfig | None = None,
) -> EdgeStudy:
    """Once a second along every visible run of every track, where the target (its velocity the
    smoothed positions' over the last 0.5 s, at least 0.5 m/s) would be within the edge margin
    in `ahead_s`: does it leave the view, and where does each forecast put it, from the true
    velocity (no filter: the edge assumption alone)?"""
    from pipeline.forecast import beyond
    from replay.tracks import visible_runs

    cfg, step = settings or EngineConfig(), 0.25
    w, h = rec.frame_size
    area = rec.georef.to_ground(np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]]))
    steer = {"held": None, "slide": 0.0, "turn back": math.radians(cfg.edge_turn_rate_deg_s)}
    errors: dict[str, dict[float, list[float]]] = {k: {hz: [] for hz in horizons} for k in steer}
    left = dict.fromkeys(horizons, 0)
    moments, lag, steps = 0, round(0.5 * rec.fps), math.ceil(max(horizons) / step)
    for track in rec.tracks.values():
        ground = rec.georef.to_ground(track.centres)
        for a, b in visible_runs(track.visible):
            for i in range(a + lag, b, round(rec.fps)):
                p, v = ground[i], (ground[i] - ground[i - lag]) / (lag / rec.fps)
                x, y = p + v * ahead_s
                bound = beyond(x, y, area, cfg.edge_margin)[0] >= 0
                if not bound or math.hypot(*v) < 0.5:
                    continue
                moments += 1
                paths = {k: _roll(p, v, area, cfg, s, step, steps) for k, s in steer.items()}
                for hz in horizons:
                    j = i + round(hz * rec.fps)
                    if j >= b:
                        left[hz] += 1
                        continue
                    for k, path in paths.items():
                        q = p + v * hz if path is None else path[round(hz / step)]
                        errors[k][hz].append(math.hypot(*(q - ground[j])))
    medians = {
        k: {hz: float(np.median(e)) if e else math.nan for hz, e in by.items()}
        for k, by in errors.items()
    }
    return EdgeStudy(Path(rec.path).name, moments, left, medians)


@dataclass(frozen=True)
class TurnStudy:
    """How well a target's own turn rate, held for the forecast, predicts recorded motion,
    against the velocity held straight (`max_turn_rate_deg_s` 0)."""

    file: str
    moments: int  # times a target moving 0.5 m/s or more was forecast
    turning: int  # of those, times its turn rate was not 0
    errors: dict[str, dict[float, list[float]]]  # "held" / "turning" -> horizon -> errors, m

    def median(self, forecast: str, horizon: float) -> float:
        e = self.errors[forecast][horizon]
        return float(np.median(e)) if e else math.nan

    def medians(self) -> dict[str, dict[float, float]]:
        return {k: {h: self.median(k, h) for h in by} for k, by in self.errors.items()}

    @classmethod
    def pooled(cls, name: str, studies: Sequence[TurnStudy]) -> TurnStudy:
        """Every moment of the studies as one."""
        first = studies[0].errors
        errors = {k: {h: [e for st in studies for e in st.errors[k][h]] for h in by}
                  for k, by in first.items()}  # fmt: skip
        moments, turning = sum(st.moments for st in studies), sum(st.turning for st in studies)
        return cls(name, moments, turning, errors)


def turn_study(
    rec: Recording,
    *,
    horizons: Sequence[float] = (2.0, 5.0, 10.0),
    settings: EngineConfig | None = None,
) -> TurnStudy:
    """Once a second along every visible run of every track, the target's velocity the smoothed
    positions' over the last 0.5 s (at least 0.5 m/s) and its turn rate the forecast's
    (`pipeline.turning.TurnRate` over that velocity, every frame, with the settings' window and
    cap): where the forecast puts it at each horizon still in view, turning at that rate or
    not (the forecast's own roll-out, no view to keep to), against where it is."""
    from pipeline.forecast import roll_out
    from pipeline.turning import TurnRate
    from replay.tracks import visible_runs

    cfg, step = settings or EngineConfig(), 0.25
    errors: dict[str, dict[float, list[float]]] = {k: {h: [] for h in horizons} for k in
                                                   ("held", "turning")}  # fmt: skip
    moments = turning = 0
    lag, steps, none = round(0.5 * rec.fps), math.ceil(max(horizons) / step), np.zeros((0, 2))
    for track in rec.tracks.values():
        ground = rec.georef.to_ground(track.centres)
        for a, b in visible_runs(track.visible):
            rate = TurnRate(cfg.turn_window_s, cfg.max_turn_rate_deg_s)
            for i in range(a + lag, b):
                p, v = ground[i], (ground[i] - ground[i - lag]) / (lag / rec.fps)
                rate.observe(i / rec.fps, v)
                if (i - a - lag) % round(rec.fps) or math.hypot(*v) < 0.5:
                    continue
                moments, w = moments + 1, rate.rate
                turning += w != 0.0
                path = roll_out(p[0], p[1], v[0], v[1], w, none, 0.0, 0.0, 0.0, step, steps)
                for h in horizons:
                    j = i + round(h * rec.fps)
                    if j < b:
                        errors["held"][h].append(math.hypot(*(p + v * h - ground[j])))
                        errors["turning"][h].append(
                            math.hypot(*(path[round(h / step)] - ground[j]))
                        )
    return TurnStudy(Path(rec.path).name, moments, turning, errors)


def _roll(
    p: np.ndarray, v: np.ndarray, area: np.ndarray, cfg: EngineConfig, steer: float | None,
    step: float, steps: int,
) -> np.ndarray | None:  # fmt: skip
    """The forecast's in-view roll-out at `steer` rad/s (None: held velocity, no roll-out)."""
    from pipeline.forecast import roll_out

    if steer is None:
        return None
    margin, look = cfg.edge_margin, cfg.edge_look_ahead_s
    return roll_out(p[0], p[1], v[0], v[1], 0.0, area, margin, look, steer, step, steps)
