"""The batch runner on real Dask clusters: a `LocalCluster` of worker processes and a `dask
scheduler` + `dask worker` started as subprocesses, against the serial run of the same scenes.

Scenes are kept small (2 targets, ground truth, 2 drones) so that each run takes seconds.
"""

from __future__ import annotations

import io
import json
import logging
import os
import re
import signal
import socket
import subprocess
import sys
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import cloudpickle
import pytest
from distributed import Client, LocalCluster
from rich.console import Console

from gcs.batch.cluster import open_backend
from gcs.batch.journal import Journal
from gcs.batch.runner import DaskBackend, SerialBackend, Unit, run_batch
from gcs.cli import main
from gcs.experiments import fly_scene, paper_config
from replay.scenario import load_scenario

# A hang detector, not a speed test: starting clusters on a loaded two-core machine (8 sessions
# sharing it) took minutes; on an idle one each test takes seconds.
pytestmark = pytest.mark.timeout(900)

TRUTH = ["--observer", "truth"]
SMALL = [*TRUTH, "--seeds", "2", "--targets", "2", "--methods", "predictive,current_position"]


def monte_carlo(tmp: Path, name: str, *extra: str) -> tuple[int, dict]:
    out = tmp / f"{name}.json"
    code = main(["experiment", "monte-carlo", *SMALL, "--no-progress", "--json", str(out), *extra])
    return code, json.loads(out.read_text()) if out.exists() else {}


def mission_times(figures: dict) -> dict[tuple[int, str], float]:
    return {(r["seed"], r["method"]): r["mission_time_s"] for r in figures["runs"]}


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> dict:
    code, figures = monte_carlo(tmp_path_factory.mktemp("serial"), "serial")
    assert code == 0
    return figures


def test_local_cluster_gives_the_serial_mission_times(serial: dict, tmp_path: Path) -> None:
    code, figures = monte_carlo(tmp_path, "local", "--workers", "2")
    assert code == 0
    assert mission_times(figures) == mission_times(serial)  # to the bit
    assert figures["predictive"] == serial["predictive"]
    assert len(figures["runs"]) == 4


@pytest.fixture
def scheduler(tmp_path: Path) -> Iterator[str]:
    """A `dask scheduler` and one `dask worker` (one process, one thread) on 127.0.0.1."""
    file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs = [
        subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(file)],
            stderr=subprocess.DEVNULL,
        )
    ]  # fmt: skip
    try:
        procs.append(
            subprocess.Popen(
                [*dask, "worker", "--scheduler-file", str(file), "--nworkers", "1",
                 "--nthreads", "1", "--no-dashboard"],
                stderr=subprocess.DEVNULL,
            )
        )  # fmt: skip
        with Client(scheduler_file=str(file), timeout=60) as client:
            client.wait_for_workers(1, timeout=120)
            address = client.scheduler.address
        yield address
    finally:
        for proc in reversed(procs):
            proc.send_signal(signal.SIGINT)
        for proc in reversed(procs):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


def test_dask_scheduler_and_worker_give_the_serial_mission_times(
    serial: dict, scheduler: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, figures = monte_carlo(tmp_path, "remote", "--scheduler", scheduler)
    assert code == 0
    assert mission_times(figures) == mission_times(serial)
    assert f"dask: {scheduler}, 1 workers" in capsys.readouterr().err


def faults_per_megabyte_array() -> float:
    """Page faults per 1 MB array made, written and dropped: about 256 (its pages) when each one
    is a fresh mmap, about 0 when the allocator reuses freed memory."""
    import resource

    import numpy as np

    np.ones(1 << 20, dtype=np.uint8)  # the first may grow the heap
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(50):
        np.ones(1 << 20, dtype=np.uint8)
    return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 50


def test_dasks_allocator_setting_makes_every_large_array_a_fresh_mmap() -> None:
    """The cost the workers are spared: a plain process given the nanny's setting."""
    code = f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
    code += "from test_batch import faults_per_megabyte_array as f; print(f())"
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert float(run.stdout) > 200, run.stderr


@pytest.mark.parametrize("where", ["local", "remote"])
def test_workers_reuse_freed_memory_as_a_plain_process_does(
    where: str, request: pytest.FixtureRequest
) -> None:
    """Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_ set; the worker plugin undoes
    what that does (a tracker scene took 40 CPU-s in such a worker against 23.5)."""
    workers = (
        {"workers": 1} if where == "local" else {"scheduler": request.getfixturevalue("scheduler")}
    )
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        with open_backend(**workers, console=Console(file=io.StringIO())) as backend:
            assert isinstance(backend, DaskBackend)
            env = backend.client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_"))
            faults = backend.client.run(faults_per_megabyte_array)
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert set(env.values()) == {"65536"}  # the nanny's setting is there ...
    assert len(faults) == 1
    assert max(faults.values()) < 16, faults  # ... and does no harm


def test_resume_runs_only_the_missing_units(serial: dict, tmp_path: Path) -> None:
    code, full = monte_carlo(tmp_path, "full")
    journal = (tmp_path / "full.jsonl").read_text().splitlines()
    assert code == 0
    assert len(journal) == 1 + 2  # the header, a unit a scene
    partial = tmp_path / "partial.jsonl"
    partial.write_text("\n".join(journal[:2]) + "\n" + journal[2][:25])  # killed mid-write
    code, resumed = monte_carlo(tmp_path, "resumed", "--resume", str(partial))
    assert code == 0
    lines = partial.read_text().splitlines()
    assert lines[:2] == journal[:2]  # the earlier run's unit, untouched
    keys = [json.loads(line)["key"] for line in lines[1:]]
    assert sorted(keys) == sorted(json.loads(line)["key"] for line in journal[1:])  # each once
    assert resumed["units_resumed"] == 1
    assert mission_times(resumed) == mission_times(full) == mission_times(serial)


def test_resume_refuses_a_journal_of_other_settings(tmp_path: Path, capsys) -> None:
    code, _ = monte_carlo(tmp_path, "first", "--seeds", "1", "--methods", "predictive")
    assert code == 0
    args = ["experiment", "monte-carlo", *TRUTH, "--targets", "3", "--seeds", "1"]
    assert main([*args, "--resume", str(tmp_path / "first.jsonl")]) == 2
    err = capsys.readouterr().err
    assert "was written by a different run" in err
    assert "Traceback" not in err


def test_unreachable_scheduler_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as sock:  # a port nothing listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    code = main(["experiment", "monte-carlo", *TRUTH, "--seeds", "1", "--scheduler", address])
    err = capsys.readouterr().err
    assert code == 2
    assert f"cannot reach the Dask scheduler at {address} within 5 s" in err
    assert "Traceback" not in err


def test_the_printed_dashboard_address_serves_the_dashboard() -> None:
    out = io.StringIO()
    with open_backend(workers=1, console=Console(file=out, width=300)):
        printed = re.search(r"dashboard (http://\S+)", out.getvalue())
        assert printed, out.getvalue()
        with urllib.request.urlopen(printed[1], timeout=120) as page:
            assert page.status == 200
            assert b"Dask" in page.read()


def flaky(marker: str) -> dict:
    """Fails the first time it runs (anywhere: the marker is a file), succeeds after."""
    path = Path(marker)
    if not path.exists():
        path.touch()
        raise RuntimeError("first attempt fails")
    return {"attempt": "second"}


@pytest.fixture(scope="module")
def local_cluster() -> Iterator[Client]:
    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # `flaky` travels to workers
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, dashboard_address=":0", silence_logs=logging.ERROR
        ) as cluster,
        Client(cluster, set_as_default=False) as client,
    ):
        yield client
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


@pytest.mark.parametrize("where", ["serial", "cluster"])
def test_a_unit_that_raises_is_retried_once_then_reported(
    where: str, request: pytest.FixtureRequest, tmp_path: Path
) -> None:
    spec = load_scenario("paper-multi").with_target_count(2)
    base = paper_config(spec)
    units = [
        Unit("good", fly_scene, (spec, 0, ("predictive",), base, True)),
        Unit("no such drone", fly_scene, (spec, 0, ("kamikaze",), base, True)),
        Unit("flaky", flaky, (str(tmp_path / "marker"),)),
    ]
    backend = (
        DaskBackend(request.getfixturevalue("local_cluster"))
        if where == "cluster"
        else SerialBackend()
    )
    with Journal(tmp_path / "run.jsonl", {"batch": "test"}) as journal:
        report = run_batch(units, backend, journal=journal)
    outcomes = {o.key: o for o in report.outcomes}
    assert [o.key for o in report.outcomes] == ["good", "no such drone", "flaky"]  # unit order
    assert outcomes["good"].ok
    assert outcomes["good"].result["runs"][0]["completed"]
    assert outcomes["flaky"].result == {"attempt": "second"}
    assert outcomes["flaky"].attempts == 2
    assert [f.key for f in report.failures] == ["no such drone"]
    assert outcomes["no such drone"].error.startswith("unknown method 'kamikaze': choose from")
    assert outcomes["no such drone"].attempts == 2
    lines = [json.loads(x) for x in (tmp_path / "run.jsonl").read_text().splitlines()]
    assert sorted((x["key"], x["ok"]) for x in lines[1:]) == [
        ("flaky", True), ("good", True), ("no such drone", False)
    ]  # fmt: skip


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_stop_signal_writes_the_summary_of_what_finished(tmp_path: Path, signum: int) -> None:
    out = tmp_path / "mc.json"
    journal = tmp_path / "mc.jsonl"
    args = ["-m", "gcs", "experiment", "monte-carlo", *SMALL, "--seeds", "20", "--json", str(out)]
    proc = subprocess.Popen(
        [sys.executable, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        _wait_for_lines(journal, 2, proc)  # the header and one finished unit
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=240)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signum, stderr
    figures = json.loads(out.read_text())
    assert figures["interrupted"] is True
    assert figures["stopped_by"] == signal.Signals(signum).name
    assert 1 <= figures["units_done"] < 20
    assert len(figures["runs"]) == 2 * figures["units_done"]  # a unit a scene, 2 drones each
    name = signal.Signals(signum).name
    assert f"interrupted by {name}: {figures['units_done']} of 20 units finished" in stdout


def _wait_for_lines(path: Path, count: int, proc: subprocess.Popen, timeout: float = 240) -> None:
    """Block until `path` has `count` complete lines (watching the file, not sleeping blind)."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the run ended before it was interrupted"
        if path.exists() and path.read_text().count("\n") >= count:
            return
        time.sleep(0.1)
    raise AssertionError(f"{path} did not reach {count} lines in {timeout} s")
