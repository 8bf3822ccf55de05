"""The numba kernels made ready before a live run, saying what happens while it takes long.

numba compiles the tracker's, the forecast's and the planner's kernels on the very first start
(about a minute on a two-core machine) and caches them on disk (`cache=True`), so later starts
only load them (about a second). Without a word the first start looked hung; here each step that
takes longer than `NOTICE_AFTER_S` says what it is doing, and how long it took, on stderr.
"""

from __future__ import annotations

import gc
import importlib
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TextIO

NOTICE_AFTER_S = 2.5  # a cached load takes 1-2 s on a busy two-core machine: quiet then

# (what the step does, the module whose `compile_kernels` it runs)
STEPS = (
    ("preparing the KCF tracker's kernels", "pipeline.tracking"),
    ("preparing the target forecast's kernels", "pipeline.forecast"),
    ("preparing the tour planner's kernels", "pipeline.planner"),
)


def prepare_kernels(*, tracker: bool = True, stream: TextIO | None = None) -> None:
    """Import the engine's stack and compile (or load) its kernels, a line for each slow step.

    `tracker` false leaves the KCF tracker out (runs that observe ground truth). Each
    `compile_kernels` runs once per process, so the engine's own calls cost nothing after this.
    """
    out = stream or sys.stderr
    steps = [s for s in STEPS if tracker or s[1] != "pipeline.tracking"]
    loading = "loading the tracker, predictor and planner"
    modules = _timed(out, loading, _import, [m for _, m in steps])
    for k, ((what, _), module) in enumerate(zip(steps, modules, strict=True), 1):
        note = (
            f"{what} ({k}/{len(steps)}): numba compiles them on the first start (about a "
            "minute in all) and loads them from its disk cache after"
        )
        _timed(out, note, module.compile_kernels)
    # What is loaded now (the imports, numba's dispatchers and their compiled kernels: ~600k
    # objects) lives as long as the process. Frozen, the collector's full passes look only at
    # what the run makes: such a pass holds the GIL, and with it the vehicle link's setpoint
    # stream (MAVSDK's resends too), for 188 ms in the soak without this.
    gc.freeze()


def _import(names: list[str]) -> list[Any]:
    return [importlib.import_module(name) for name in names]


def _timed(out: TextIO, what: str, step: Callable[..., Any], *args: Any) -> Any:
    """Run `step(*args)`; if it outlasts `NOTICE_AFTER_S`, say `what` then, and its time after."""
    said = threading.Event()

    def announce() -> None:
        said.set()
        print(f"uavgcs: {what} ...", file=out, flush=True)

    timer = threading.Timer(NOTICE_AFTER_S, announce)
    timer.daemon = True
    start = time.perf_counter()
    timer.start()
    try:
        return step(*args)
    finally:
        timer.cancel()
        timer.join()
        if said.is_set():
            print(f"uavgcs: ... done in {time.perf_counter() - start:.1f} s", file=out, flush=True)
