"""Start-up: help and option errors import no heavy stack; slow kernel steps say what they do."""

from __future__ import annotations

import io
import subprocess
import sys
import threading

import pytest

from gcs import kernels
from gcs.cli.bench_options import BENCHES

HEAVY = ("numba", "filterpy", "matplotlib", "cv2", "mavsdk", "textual", "scipy")
COMMANDS = (
    "synth", "bench", "info", "record-sequence", "replay", "sim-vehicle", "fly", "experiment",
    "console", "demo",
)  # fmt: skip


def _imported_after(argv: list[str]) -> set[str]:
    """Heavy top-level packages imported by `uavgcs ARGV` (run in a fresh interpreter)."""
    code = (
        "import sys\nfrom gcs.cli import main\n"
        f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
        f"print('imported:', *(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run(  # stdout: the help, then the marker line
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    return set(out.strip().splitlines()[-1].split()[1:])


def test_top_level_help_imports_nothing_heavy():
    assert _imported_after(["--help"]) == set()


@pytest.mark.parametrize("command", COMMANDS)
def test_subcommand_help_imports_nothing_heavy(command):
    argv = [command, "paper-multi", "--help"] if command == "experiment" else [command, "--help"]
    assert _imported_after(argv) & {"numba", "filterpy", "matplotlib", "mavsdk", "textual"} == set()


@pytest.mark.parametrize("kind", BENCHES)
def test_a_benchmarks_help_and_option_errors_import_nothing_heavy(kind):
    """Each benchmark's stack (OpenCV, filterpy, MAVSDK, the console) loads only to measure."""
    assert _imported_after(["bench", kind, "--help"]) == set()
    assert _imported_after(["bench", kind, "--no-such-option"]) == set()


def test_a_missing_recording_fails_before_the_engine_loads():
    assert "numba" not in _imported_after(["replay", "/nonexistent/x.mcap"])


def test_every_command_is_listed_with_its_help(capsys):
    from gcs.cli import main

    with pytest.raises(SystemExit):
        main(["--help"])
    listing = capsys.readouterr().out
    for command in COMMANDS:
        assert command in listing


class _Said(io.StringIO):
    """A stream that tells when something was written to it."""

    def __init__(self) -> None:
        super().__init__()
        self.written = threading.Event()

    def write(self, text: str) -> int:
        self.written.set()
        return super().write(text)


def test_a_slow_step_says_what_it_does_and_how_long_it_took(monkeypatch):
    monkeypatch.setattr(kernels, "NOTICE_AFTER_S", 0.0)
    out = _Said()
    # the step ends only once the notice is out: no sleeps, no timing assumptions
    assert kernels._timed(out, "compiling things", lambda: out.written.wait(10) and 7) == 7
    lines = out.getvalue().splitlines()
    assert lines[0] == "uavgcs: compiling things ..."
    assert lines[1].startswith("uavgcs: ... done in ")


def test_a_quick_step_says_nothing():
    out = io.StringIO()
    kernels._timed(out, "compiling things", lambda: None)
    assert out.getvalue() == ""


def test_prepare_kernels_leaves_the_tracker_out_when_asked(monkeypatch):
    monkeypatch.setattr(kernels, "NOTICE_AFTER_S", 0.0)
    out = _Said()
    kernels.prepare_kernels(tracker=False, stream=out)  # cached or compiled: every step notes
    text = out.getvalue()
    assert "forecast" in text
    assert "planner" in text
    assert "KCF" not in text
