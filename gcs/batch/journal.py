"""The JSON-lines journal of a batch: nothing a long run computed is lost, and it can resume.

Line 1 is a header naming the batch and the settings every unit ran with; each further line is one
finished unit (`key`, `ok`, `attempts`, and its `result` or `error`), appended and flushed as the
unit finishes, so a killed run leaves every finished unit on disk. `--resume FILE` reads the file
back: units that succeeded are skipped, failed ones run again, and a header that does not match
the new run's settings is refused (mixing two runs' scenes would make a figure of neither).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO, Any

from gcs.batch.runner import Outcome
from gcs.bench.report import jsonable
from pipeline.errors import ConfigError, GcsError
from replay.output_files import write_text


def journal_path(summary_json: str | Path) -> Path:
    """Where the journal of a run that writes `--json X.json` goes: X.jsonl beside it."""
    return Path(summary_json).with_suffix(".jsonl")


class Journal:
    """An open journal: `done` holds the units an earlier run finished; `append` adds one."""

    def __init__(self, path: Path, header: dict[str, Any], *, resume: bool = False) -> None:
        self.path = path
        self.header = _canonical(header)
        self.done: dict[str, Outcome] = {}
        self.dropped = 0  # unreadable lines left by a run killed mid-write
        lines: list[str] = []
        if resume:
            lines = self._read_earlier()
        # Written whole beside it, then renamed over it: a half-written last line of a killed run
        # must not swallow the next record, and the earlier records are never half rewritten.
        write_text(path, "".join(f"{line}\n" for line in [json.dumps(self.header), *lines]))
        try:
            self._file: IO[str] = path.open("a", encoding="utf-8")
        except OSError as exc:
            raise GcsError(f"cannot write the journal {path}: {exc.strerror}") from exc

    def _read_earlier(self) -> list[str]:
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ConfigError(f"--resume {self.path}: no such file") from None
        except OSError as exc:
            raise ConfigError(f"cannot read the journal {self.path}: {exc.strerror}") from exc
        first, *rest = text.splitlines() or [""]
        try:
            header = json.loads(first)
        except ValueError:
            header = None
        if not isinstance(header, dict) or "batch" not in header:
            raise ConfigError(f"{self.path} is not a batch journal (no header line)")
        if header != self.header:
            raise ConfigError(
                f"{self.path} was written by a different run: {_difference(header, self.header)}"
            )
        kept = []
        for line in rest:
            record = _record(line)
            if record is None:
                self.dropped += 1
                continue
            kept.append(line)
            if record.ok:
                self.done[record.key] = record
            else:
                self.done.pop(record.key, None)  # failed last time: run it again
        return kept

    def append(self, outcome: Outcome) -> None:
        body: dict[str, Any] = {"key": outcome.key, "ok": outcome.ok, "attempts": outcome.attempts}
        body.update({"result": outcome.result} if outcome.ok else {"error": outcome.error})
        self._file.write(json.dumps(body, default=jsonable) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _record(line: str) -> Outcome | None:
    try:
        body = json.loads(line)
        return Outcome(body["key"], body.get("result"), body.get("error"), int(body["attempts"]))
    except (ValueError, KeyError, TypeError):
        return None


def _canonical(header: dict[str, Any]) -> dict[str, Any]:
    """The header as it reads back from JSON (tuples become lists), so that it compares equal."""
    return json.loads(json.dumps(header, default=jsonable))


def _difference(old: dict[str, Any], new: dict[str, Any]) -> str:
    flat_old, flat_new = _flatten(old), _flatten(new)
    keys = sorted(
        k for k in flat_old.keys() | flat_new.keys() if flat_old.get(k) != flat_new.get(k)
    )
    shown = ", ".join(f"{k} {flat_old.get(k)!r} there, {flat_new.get(k)!r} now" for k in keys[:3])
    return shown + (f" (and {len(keys) - 3} more)" if len(keys) > 3 else "")


def _flatten(body: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in body.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out
