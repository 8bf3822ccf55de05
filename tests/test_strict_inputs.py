"""Every ordinary mistake is one line on stderr with a non-zero exit: never "internal error".

Each case is one the reliability review (issue 18) found reported as an internal error or taken
silently; the real command runs on real files, sockets and permissions.
"""

from __future__ import annotations

import importlib
import json
import socket
from pathlib import Path

import pytest
from mcap.writer import Writer
from mcap_recordings import small_scene
from unprivileged import as_nobody, open_folder

from gcs.cli import main
from pipeline.planner import MAX_TARGETS
from replay.mcap_writer import record_frames


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("strict") / "c.mcap"
    record_frames(small_scene(frames=3), path, {"scenario": "paper-multi", "seed": 3})
    return path


def _one_line_error(capsys, argv: list[str], expect: str) -> None:
    try:
        code = main(argv)
    except SystemExit as usage_error:  # argparse: the usage, then one error line, exit 2
        code = usage_error.code
    err = capsys.readouterr().err.strip()
    assert code != 0, argv
    assert "internal error" not in err, err
    # one error line (notes such as a first start's kernel compilation may come before it)
    errors = [line for line in err.splitlines() if "error" in line]
    assert len(errors) == 1, err
    assert expect in errors[0], err


def test_a_recording_cut_inside_its_header_is_damaged_not_internal(
    recording: Path, tmp_path: Path, capsys
) -> None:
    data = recording.read_bytes()
    cut = tmp_path / "cut.mcap"
    for size in range(9, 45):  # magic, then inside the header record and the one after it
        cut.write_bytes(data[:size])
        assert main(["info", str(cut)]) == 2, size
        out = capsys.readouterr()
        assert "DAMAGED" in out.out, size
        assert "internal error" not in out.err, size
        _one_line_error(capsys, ["replay", str(cut), "--no-progress"], "damaged")


def test_an_unreadable_recording_is_one_line(recording: Path, capsys) -> None:
    main(["info", str(recording)])  # imports before the permissions drop
    capsys.readouterr()
    with open_folder() as folder:
        locked = folder / "locked.mcap"
        locked.write_bytes(recording.read_bytes())
        locked.chmod(0)
        with as_nobody():
            _one_line_error(capsys, ["info", str(locked)], "Permission denied")


def test_an_unindexed_damaged_recording_says_damaged(tmp_path: Path, capsys) -> None:
    """Messages outside chunks, with a summary of statistics but no chunk index, garbled in the
    middle: info reads it front to back (as --validate and replay do) and finds the damage,
    instead of showing the summary's message count as if all were well."""
    path = tmp_path / "unchunked.mcap"
    writer = Writer(str(path), use_chunking=False)
    writer.start(profile="", library="tests")
    channel = writer.register_channel("/events", "json", 0)
    for i in range(17):
        writer.add_message(channel, log_time=i, data=b'{"i": %d}' % i, publish_time=i)
    writer.finish()
    data = bytearray(path.read_bytes())
    at = data.index(b'{"i": 5}') - 30  # inside the record framing before message 5
    data[at : at + 8] = b"\xff" * 8
    path.write_bytes(bytes(data))
    for argv in (["info", str(path)], ["info", str(path), "--validate"]):
        assert main(argv) == 2
        assert "DAMAGED" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("config", "expect"),
    [
        (b"\x00\xff\xfe binary", "is not text"),
        (b'[mission]\ndrone_speed = "fast"\n', "drone_speed must be"),
        (b"[mission]\ndrone_speed = 1e308\n", "drone_speed must be"),
        (b'[mission]\nuse_velocity = "no"\n', "use_velocity must be true or false"),
        (b"mission = 3\n", "must be a table"),
    ],
)
def test_bad_configs_are_one_line(
    config: bytes, expect: str, recording: Path, tmp_path: Path, capsys
) -> None:
    path = tmp_path / "m.toml"
    path.write_bytes(config)
    _one_line_error(
        capsys, ["replay", str(recording), "--config", str(path), "--no-progress"], expect
    )


@pytest.mark.parametrize(
    ("argv", "expect"),
    [
        (["synth", "--seed", "-1", "--frames", "2", "--out", "{tmp}/x.mcap"], "seed"),
        (["experiment", "paper-single", "--seed", "-1", "--observer", "truth"], "seed"),
        (["fly", "--vehicle", "kinematic", "--max-time", "inf"], "--max-time"),
        (["synth", "--fps", "1e12", "--out", "{tmp}/y.mcap"], "fps"),
        (["synth", "--fps", "nan", "--out", "{tmp}/y.mcap"], "fps"),
        (["bench", "planning", "--scenes", "0", "--skip-tsplib"], "--scenes"),
        (["bench", "planning", "--time-limit", "inf", "--skip-tsplib"], "--time-limit"),
        (["bench", "soak", "--packet-loss", "120"], "--packet-loss must be 0..99"),
        (["bench", "soak", "--outage-every", "3:5"], "--outage-every P:D needs 0 < D < P"),
        (["bench", "soak", "--outage-every", "x"], "expected two times in seconds as A:B"),
        (["sim-vehicle", "--outage", "5-8"], "expected two times in seconds as A:B"),
        (["bench", "vehicle", "--vehicle", "kinematic"], "--vehicle sim or a URL"),
        (["bench", "vehicle", "--vehicle", "udp:14540"], "expected kinematic, sim or a URL"),
        # a mistyped video name says so, before what else it would need (a georeference)
        (["replay", "{tmp}/nothere.mp4"], "nothere.mp4: no such video file"),
        (["replay-batch", "{tmp}/nothere.mcap", "--out", "{tmp}/out"], "no such recording"),
        (["experiment", "tracks", "{tmp}/t.txt", "--json", "{tmp}/t.txt"], "is the input"),
    ],
)
def test_bad_options_are_one_line(argv: list[str], expect: str, tmp_path: Path, capsys) -> None:
    (tmp_path / "t.txt").write_text("1,1,10,10,5,5,1,-1,-1,-1\n")
    _one_line_error(capsys, [a.format(tmp=tmp_path) for a in argv], expect)


def test_more_targets_than_one_mission_plans_for_is_one_line(
    recording: Path, tmp_path: Path, capsys
) -> None:
    many = tmp_path / "many.json"
    many.write_text(json.dumps([[10 * k, 10, 5, 5] for k in range(MAX_TARGETS + 1)]))
    _one_line_error(
        capsys,
        ["replay", str(recording), "--targets", str(many), "--no-progress"],
        f"holds {MAX_TARGETS + 1} target boxes; one mission plans for at most {MAX_TARGETS}",
    )


def test_a_second_simulator_on_a_busy_port_is_one_line(capsys) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        _one_line_error(
            capsys,
            ["sim-vehicle", "--connect", f"udpin://127.0.0.1:{port}", "--duration", "1"],
            "the port is in use",
        )


def test_unreadable_configs_targets_and_sequences_are_one_line(recording: Path, capsys) -> None:
    importlib.import_module("gcs.cli.record_sequence")  # before the permissions drop
    from gcs.replay_run import load_targets
    from pipeline.engine_config import EngineConfig
    from pipeline.errors import GcsError

    main(["info", str(recording)])
    capsys.readouterr()
    with open_folder() as folder:
        folder.chmod(0o777)
        config, targets = folder / "m.toml", folder / "t.json"
        config.write_text("[mission]\n")
        targets.write_text("[[1, 1, 5, 5]]")
        seq = folder / "seq"
        (seq / "img").mkdir(parents=True)
        (seq / "img" / "000001.jpg").write_bytes(b"")
        for path in (config, targets, seq / "img"):
            path.chmod(0)
        with as_nobody():
            for load, path, expect in (
                (EngineConfig.from_toml, config, "cannot read mission config"),
                (load_targets, targets, "cannot read targets"),
            ):
                with pytest.raises(GcsError, match=expect):
                    load(path)
            out = folder / "o.mcap"
            _one_line_error(capsys, ["record-sequence", str(seq), "--out", str(out)], "cannot list")
            _one_line_error(capsys, ["info", str(recording)], "Permission denied")  # root's folder
