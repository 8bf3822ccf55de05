"""Property: no damaged MCAP file makes the reader raise anything but a one-line `GcsError`.

Mutations of real recordings (ours, indexed and chunked; a stream-only one with no summary):
truncation at every record boundary (and a few bytes either side), byte flips, duplicated and
reordered records, record lengths overflowed. On every case `inspect_mcap` (with and without
`--validate`) and a full pass of `McapFrameSource` must end within the alarm, either reading
what is readable or with a `GcsError`; any other exception is a bug. `UAVGCS_FUZZ_CASES` sets the
number of cases (see tests/fuzzing.py).
"""

from __future__ import annotations

import itertools
import struct
from pathlib import Path

import pytest
from fuzzing import CASES, FUZZ, OUTCOMES, no_hang
from hypothesis import given
from hypothesis import strategies as st
from mcap.stream_reader import StreamReader
from mcap_recordings import foxglove_recording, small_scene

from pipeline.errors import GcsError
from replay.mcap_info import inspect_mcap
from replay.mcap_source import McapFrameSource
from replay.mcap_writer import MissionRecorder

HUGE = (2**63 - 1, 2**64 - 1, 2**32, 2**31 - 1, 0xFFFF_FFFF)


def _ours(path: Path) -> None:
    with MissionRecorder(path, {"scenario": "paper-multi"}, flush_s=0.05) as recorder:
        for frame in small_scene(frames=4):
            recorder.write_frame(frame)
            recorder.write_json("events", frame.timestamp, {"frame": frame.index})


@pytest.fixture(scope="module")
def seeds(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[bytes, list[int]]]:
    """Each seed file's bytes and its record boundaries (offsets where a record starts)."""
    root = tmp_path_factory.mktemp("fuzz-seeds")
    _ours(root / "ours.mcap")
    foxglove_recording(root / "stream.mcap", frames=3, indexed=False, compressed=False)
    out = {}
    for name in ("ours", "stream"):
        data = (root / f"{name}.mcap").read_bytes()
        out[name] = (data, _boundaries(root / f"{name}.mcap"))
    return out


def _boundaries(path: Path) -> list[int]:
    with path.open("rb") as f:
        reader = StreamReader(f, skip_magic=False)
        starts = [8]  # the header record, after the magic
        for _ in reader.records:
            starts.append(f.tell())
    return starts


@st.composite
def mutations(draw: st.DrawFn, seeds: dict[str, tuple[bytes, list[int]]]) -> tuple[str, bytes]:
    name = draw(st.sampled_from(sorted(seeds)))
    data, starts = seeds[name]
    kind = draw(st.sampled_from(("truncate", "flip", "duplicate", "reorder", "length", "word")))
    buf = bytearray(data)
    if kind == "truncate":
        cut = draw(st.sampled_from(starts)) + draw(st.integers(-3, 3))
        return kind, bytes(buf[: max(cut, 0)])
    if kind == "flip":
        for _ in range(draw(st.integers(1, 8))):
            at = draw(st.integers(0, len(buf) - 1))
            buf[at] ^= draw(st.integers(1, 255))
        return kind, bytes(buf)
    records = [buf[a:b] for a, b in itertools.pairwise(starts)]
    head, tail = buf[: starts[0]], buf[starts[-1] :]
    i = draw(st.integers(0, len(records) - 1))
    if kind == "duplicate":
        records.insert(draw(st.integers(0, len(records))), records[i])
    elif kind == "reorder":
        j = draw(st.integers(0, len(records) - 1))
        records[i], records[j] = records[j], records[i]
    elif kind == "length":  # the record's own u64 length, after its opcode
        length = draw(st.sampled_from(HUGE) | st.integers(0, 2**64 - 1))
        records[i] = records[i][:1] + struct.pack("<Q", length) + records[i][9:]
    else:  # a u32 inside a record (string, map or array lengths, ids) set large
        rec = records[i]
        if len(rec) > 13:
            at = draw(st.integers(9, len(rec) - 4))
            rec[at : at + 4] = struct.pack("<I", draw(st.sampled_from(HUGE[2:])) & 0xFFFF_FFFF)
    return kind, bytes(head + b"".join(records) + tail)


@pytest.mark.timeout(max(120, CASES // 2))
def test_damaged_recordings_give_gcs_errors_only(seeds, tmp_path_factory) -> None:
    path = tmp_path_factory.mktemp("fuzz") / "case.mcap"

    @FUZZ
    @given(mutations(seeds))
    def read_everything(case: tuple[str, bytes]) -> None:
        kind, data = case
        path.write_bytes(data)
        try:
            with no_hang():
                inspect_mcap(path)
                inspect_mcap(path, validate=True)
                for _ in McapFrameSource(path):
                    pass
        except GcsError:
            OUTCOMES[f"mcap {kind}: one-line error"] += 1
        else:
            OUTCOMES[f"mcap {kind}: read"] += 1

    read_everything()
    print(f"\nMCAP fuzz cases: {dict(sorted(o for o in OUTCOMES.items() if 'mcap' in o[0]))}")
