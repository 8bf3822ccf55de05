"""Every numba kernel the engine runs lets go of the GIL while it runs.

The link's setpoint stream (its event loop and MAVSDK's own resends, whose callbacks need the GIL)
shares the process with the engine: a kernel holding the GIL for a re-plan's iterations holds the
stream back for as long. Measured: the GIL held 2 s (a call that keeps it) stopped the vehicle's
setpoints and the simulator fell back to HOLD (offboard loss)."""

from __future__ import annotations

import importlib
import pkgutil

from numba.core.registry import CPUDispatcher

import pipeline


def test_every_kernel_in_the_pipeline_releases_the_gil() -> None:
    kernels, holding = 0, []
    for info in pkgutil.iter_modules(pipeline.__path__):
        module = importlib.import_module(f"pipeline.{info.name}")
        for name, obj in vars(module).items():
            if not isinstance(obj, CPUDispatcher) or obj.__module__ != module.__name__:
                continue
            kernels += 1
            if obj.targetoptions.get("inline") == "always":
                continue  # compiled into its callers, which are checked themselves
            if not obj.targetoptions.get("nogil"):
                holding.append(f"{module.__name__}.{name}")
    assert kernels > 20  # the walk found the kernels at all
    assert not holding, f"kernels that keep the GIL: {holding}"
