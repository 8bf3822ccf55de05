"""`uavgcs bench soak --minutes N`: missions back to back against the simulator, under faults.

One simulator process (`--packet-loss`, 10 % each way; the link silent for the last D s of every P
s, `--outage-every P:D`, 60:4; a fresh battery after each landing) and one MAVSDK link for the whole
run, as a ground station that stays up all day; a new engine for every mission on the next seed of a
synthetic scene, with ground truth as the observer (the soak is about the link, the vehicle and
memory, not the tracker). Each mission is complete (every target visited, home, landed) or aborted,
with why. Measured: memory (resident set of this process) before the first mission and between
missions (each mission's scene, engine and result released first), the longest setpoint
gap the vehicle saw in OFFBOARD outside the outages (the simulator's count) beside the longest gap
between the link's own sends while a mission flew offboard, and re-plans per minute.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import gc
import re
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.bench.report import print_table, write_json
from gcs.link.control import ControlMode
from pipeline.engine import MissionEngine, MissionState
from pipeline.engine_config import EngineConfig
from pipeline.errors import ConfigError, VehicleError
from pipeline.mission import run_mission
from pipeline.observe import TruthObserver
from replay.scenario import load_scenario
from replay.synthetic import SyntheticScene

if TYPE_CHECKING:
    from gcs.link.mavsdk_vehicle import MavsdkVehicle
    from pipeline.snapshot import Snapshot
    from pipeline.types import Frame


def run(args: argparse.Namespace) -> int:
    if not 0.1 <= args.minutes <= 24 * 60:
        raise ConfigError(f"--minutes must be 0.1..1440, got {args.minutes:g}")
    if not 0.0 <= args.packet_loss < 100.0:
        raise ConfigError(f"--packet-loss must be 0..99 per cent, got {args.packet_loss:g}")
    every, outage = args.outage_every
    if not 0.0 < outage < every:
        raise ConfigError(f"--outage-every P:D needs 0 < D < P, got {every:g}:{outage:g}")
    if args.targets < 1:
        raise ConfigError(f"--targets must be at least 1, got {args.targets}")
    from gcs.kernels import prepare_kernels

    prepare_kernels(tracker=False)
    from gcs.link.core import LinkConfig
    from gcs.link.mavsdk_vehicle import MavsdkVehicle
    from gcs.sim.process import sim_process

    faults = [
        "--packet-loss", f"{args.packet_loss:g}", "--seed", str(args.seed),
        "--outage-every", f"{every:g}:{outage:g}", "--swap-battery",
    ]  # fmt: skip
    with (
        tempfile.TemporaryDirectory() as tmp,
        sim_process(Path(tmp) / "sim.log", faults, args.time_scale) as sim,
    ):
        links = _Links(lambda: MavsdkVehicle(LinkConfig(url=sim.gcs_url)))
        try:
            figures = _soak(args, links)
        finally:
            links.close()
        figures["vehicle_setpoint_gap_max_ms"] = _vehicle_gap_ms(sim.output())
    _report(args, figures)
    return 0


class _Links:
    """The link the soak flies through; after an aborted mission, a new one (reconnected)."""

    def __init__(self, make: Callable[[], MavsdkVehicle]) -> None:
        self._make = make
        self.vehicle = make()
        self.vehicle.connect()
        self.made = 1

    def replace(self) -> None:
        """Land the vehicle if it flies, wait for it down, and connect a new link to it."""
        with contextlib.suppress(VehicleError):  # in an outage: the wait below covers it
            self.vehicle.abort()
        self.vehicle.wait_for(lambda t: not t.in_air and not t.armed, 120.0)
        self.vehicle.close()
        self.vehicle = self._make()
        for _ in range(10):  # an outage may be under way
            try:
                self.vehicle.connect()
                break
            except VehicleError:
                self.vehicle.close()
                self.vehicle = self._make()
        self.made += 1

    def close(self) -> None:
        self.vehicle.close()


def _soak(args: argparse.Namespace, links: _Links) -> dict:
    gc.collect()
    rss_start = _rss_mb()
    t0 = time.monotonic()
    end = t0 + 60.0 * args.minutes
    missions: list[dict] = []
    gaps: list[float] = []
    gc_pauses = _GcPauses()
    while time.monotonic() < end:
        record = _fly_one(args, args.seed + len(missions), links, gaps, gc_pauses)
        # What this process holds between missions, once the mission's scene, engine and
        # result are gone: measured inside a mission, its own working set (frames read ahead,
        # plans, about 25 MB) would count as growth.
        record |= _holdings()  # (collects garbage first)
        record["rss_mb"] = _rss_mb()
        missions.append(record)
    minutes = (time.monotonic() - t0) / 60.0
    aborted = [m for m in missions if not m["completed"]]
    return {
        "minutes": minutes,
        "missions": len(missions),
        "completed": len(missions) - len(aborted),
        "aborted": len(aborted),
        "aborted_why": dict(collections.Counter(_short(m["why"]) for m in aborted)),
        "rss_start_mb": rss_start,
        "rss_end_mb": _rss_mb(),
        "rss_peak_mb": _rss_mb("VmHWM:"),  # the most it ever held, inside a mission too
        "setpoint_gap_max_ms": max(gaps) * 1000.0 if gaps else None,
        "setpoint_gaps": len(gaps),
        "replans_per_minute": sum(m["replans"] for m in missions) / minutes,
        # the garbage collector's longest pause while a mission flew (it holds the GIL, and
        # with it the link's stream), by generation
        "gc_pause_max_ms": {str(g): 1000.0 * p for g, p in gc_pauses.longest.items()},
        "links_made": links.made,
        "faults": {
            "packet_loss_pct": args.packet_loss,
            "outage_s": args.outage_every[1],
            "outage_every_s": args.outage_every[0],
        },
        "time_scale": args.time_scale,
        "scenario": args.scenario,
        "targets": args.targets,
        "mission_list": missions,
    }


def _fly_one(
    args: argparse.Namespace, seed: int, links: _Links, gaps: list[float], gc_pauses: _GcPauses
) -> dict:
    """Fly the mission on `seed` through the soak's link; its record (complete or why not)."""
    spec = load_scenario(args.scenario).with_target_count(args.targets)
    spec = spec.replace(fps=10.0, duration_s=180.0)  # as `uavgcs fly` runs it
    scene = SyntheticScene(spec, seed=seed)
    vehicle = links.vehicle
    engine = MissionEngine(EngineConfig(altitude=10.0), observer=TruthObserver())
    polled = [time.monotonic()]

    def on_step(_frame: Frame, snap: Snapshot) -> None:
        # Gaps between setpoints streamed while the mission flies offboard (the stream is
        # off, by design, during take-off, landing and between missions).
        now = time.monotonic()
        flying = snap.mission is MissionState.ACTIVE
        if flying and vehicle.control is ControlMode.OFFBOARD and now - polled[0] > 2.0:
            gaps.extend(vehicle.setpoint_intervals(since=polled[0]))
            polled[0] = now
        elif not flying or vehicle.control is not ControlMode.OFFBOARD:
            polled[0] = now

    started = time.monotonic()
    record: dict = {"seed": seed}
    try:
        with gc_pauses.timing():
            result = run_mission(
                scene, engine, vehicle, time_scale=args.time_scale, on_step=on_step
            )
        s = result.summary
        record |= {"completed": s.completed and result.landed, "ended_by": result.ended_by}
        if not record["completed"]:
            record["why"] = f"ended by {result.ended_by}, {s.targets_visited}/{s.targets_total}"
        record["replans"] = s.replans
    except VehicleError as exc:
        record |= {"completed": False, "ended_by": "vehicle error", "why": str(exc)}
        record["replans"] = engine.summary().replans
        record["events"] = vehicle.events()
        links.replace()
    record["wall_s"] = time.monotonic() - started
    record.setdefault("events", vehicle.events())
    return record


class _GcPauses:
    """The garbage collector's longest pause per generation, timed while `timing()` is open."""

    def __init__(self) -> None:
        self.longest: dict[int, float] = {}
        self._t0 = 0.0

    def _on_gc(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._t0 = time.perf_counter()
            return
        g = int(info["generation"])
        self.longest[g] = max(self.longest.get(g, 0.0), time.perf_counter() - self._t0)

    @contextlib.contextmanager
    def timing(self) -> Iterator[None]:
        gc.callbacks.append(self._on_gc)
        try:
            yield
        finally:
            gc.callbacks.remove(self._on_gc)


def _vehicle_gap_ms(log: str) -> float | None:
    """The simulator's own longest setpoint gap (its last status line's `gap=`): setpoints as
    the vehicle received them in OFFBOARD, outages left out. MAVSDK's offboard plugin resends
    the last setpoint at 20 Hz from its own thread, so this is the stream PX4 watches; the
    link's sends (`setpoint_gap_max_ms`) are the updates of it, on the engine's process."""
    found = re.findall(r" gap=(\d+)ms", log)
    return float(found[-1]) if found else None


def _short(why: str) -> str:
    """A reason without its numbers and times, so like aborts count together."""
    head = why.split(":")[0]
    return head[:80]


def _holdings() -> dict:
    """What could pile up mission after mission: Python objects (after a collection), memory
    Python allocated, threads, open files and child processes (MAVSDK servers)."""
    gc.collect()
    me = Path("/proc/self")
    kids = sum(len((task / "children").read_text().split()) for task in (me / "task").iterdir())
    return {
        "py_objects": len(gc.get_objects()),
        "py_blocks": sys.getallocatedblocks(),
        "threads": threading.active_count(),
        "os_threads": len(list((me / "task").iterdir())),
        "open_files": len(list((me / "fd").iterdir())),
        "child_processes": kids,
    }


def _rss_mb(field: str = "VmRSS:") -> float:
    """This process's resident set (Linux /proc), MB; `VmHWM:` for its peak so far."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def _report(args: argparse.Namespace, f: dict) -> None:
    why = "; ".join(f"{k} x{n}" for k, n in f["aborted_why"].items()) or "-"
    print_table(
        f"Soak: {f['minutes']:.1f} min of {args.scenario} missions ({args.targets} targets) "
        f"against the simulator, {args.packet_loss:g} % loss, {args.outage_every[1]:g} s outage "
        f"every {args.outage_every[0]:g} s",
        ["measure", "value"],
        [
            ["missions", f["missions"]],
            ["completed", f["completed"]],
            ["aborted (why)", f"{f['aborted']} ({why})"],
            ["memory at start, MB", f["rss_start_mb"]],
            ["memory at end, MB", f["rss_end_mb"]],
            ["memory at its peak, MB", f["rss_peak_mb"]],
            ["longest setpoint gap at the vehicle, ms", f["vehicle_setpoint_gap_max_ms"]],
            ["longest gap between the link's setpoint sends, ms", f["setpoint_gap_max_ms"]],
            ["re-plans per minute", f["replans_per_minute"]],
        ],
        explain={
            "measure": "missions flown back to back; completed: every target visited, home and "
            "landed; aborted: ended with an error (why, and how often); memory: resident set "
            "of this process before the first mission and after the last (each mission's objects "
            "released first), and at its peak (inside a mission too); setpoint gap at the "
            "vehicle: the longest time the simulator went "
            "without a setpoint in OFFBOARD, outages left out (MAVSDK resends the last one at "
            "20 Hz from its own thread); between the link's sends: the longest time between "
            "two setpoint updates this process sent while the mission flew offboard",
            "value": "the figure the row names, in its unit",
        },
    )
    write_json(args.json, f)
