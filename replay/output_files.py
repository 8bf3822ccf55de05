"""Output files that lose nothing: checked before a run, written whole or not at all.

A run can take minutes; finding out at its end that `--json` names a directory, a folder that
does not exist or the very recording being read throws the run away (or, worse, the input).
`check_outputs` is called before any work with every output and input of a command, and says
what is wrong in one line. Writers then go through `replacing`: the bytes go to a temporary file
beside the target (same directory, so the rename is atomic on one file system) and are renamed
over the target only once complete, so an existing file is never left half-written by a failed,
interrupted or killed run. Recordings are the one exception: a recording should survive the
process being killed, so `MissionRecorder` streams into `partial_path(out)` and renames on a clean
finish, leaving the readable partial file behind otherwise.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path

from pipeline.errors import ConfigError, GcsError


def partial_path(path: Path) -> Path:
    """Where an output is written until it is complete: `run.mcap` -> `run.partial.mcap`.

    The extension stays last, so tools that pick a format by name (matplotlib, OpenCV, Foxglove)
    still read the partial file.
    """
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def check_outputs(
    outputs: Mapping[str, Path | str | None],
    inputs: Iterable[Path | str | None] = (),
    *,
    folders: Iterable[str] = (),
) -> None:
    """Raise a one-line `ConfigError` naming the option when an output cannot be written safely.

    `outputs` maps an option name (`--json`) to its path (None: not asked for); `folders` names
    the options whose output is a directory. A file output must not be a directory, its parent
    must exist and be writable, and it must not be one of the `inputs` or another output; files
    are compared by device and inode (so a hard link or a symlink to the input is caught) and,
    for files that do not exist yet, by their resolved path.
    """
    folder_options = set(folders)
    sources = [(p, _identity(Path(p))) for p in inputs if p is not None]
    seen: dict[object, str] = {}
    for option, raw in outputs.items():
        if raw is None or raw == "":
            continue
        path = Path(raw)
        if option in folder_options:
            _check_folder(option, path)
        else:
            _check_file(option, path)
        identity = _identity(path)
        for source, source_identity in sources:
            if source_identity in (identity, _identity(partial_path(path))):
                raise ConfigError(f"{option} {path} is the input {source}: it would be overwritten")
        if identity in seen:
            raise ConfigError(f"{option} {path} is also {seen[identity]}: give each its own file")
        seen[identity] = option


def _check_file(option: str, path: Path) -> None:
    if path.is_dir():
        raise ConfigError(f"{option} {path} is a directory, not a file")
    parent = path.parent
    if not parent.is_dir():
        raise ConfigError(f"{option} {path}: the folder {parent} does not exist")
    if not _may(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: no permission to write in {parent}")
    if path.exists() and not _may(path, os.W_OK):
        raise ConfigError(f"{option} {path} is read-only")


def _check_folder(option: str, path: Path) -> None:
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {path} is a file, not a folder")
    existing = next(p for p in (path, *path.parents) if p.exists())
    if not existing.is_dir():
        raise ConfigError(f"{option} {path}: {existing} is a file, not a folder")
    if not _may(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: no permission to write in {existing}")


def _may(path: Path, mode: int) -> bool:
    """`os.access` for the effective user (the one that will write), where the OS can tell."""
    return os.access(path, mode, effective_ids=os.access in os.supports_effective_ids)


def _identity(path: Path) -> object:
    """(device, inode) of an existing file, else its resolved path."""
    try:
        st = path.stat()
    except OSError:
        return str(path.resolve())
    return (st.st_dev, st.st_ino)


def _target(path: Path) -> Path:
    """The file a write to `path` should end up in: through a symlink, its target."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


@contextmanager
def replacing(path: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on a clean exit it replaces `path`, else it is
    removed and `path` is left as it was. OS errors become one-line `GcsError`s."""
    target = _target(Path(path))
    temp = partial_path(target)
    try:
        yield temp
        os.replace(temp, target)
    except OSError as exc:
        _remove(temp)
        raise GcsError(f"cannot write {path}: {exc.strerror or exc}") from exc
    except BaseException:
        _remove(temp)
        raise


def move_into(partial: Path, out: Path) -> None:
    """Move a folder written whole at `partial` into `out`, file by file, then remove `partial`.

    An earlier output's files of the same names are replaced (each rename is atomic); nothing
    else in `out` is touched, so an `--out` that holds other files (even `.`) keeps them."""
    try:
        for src in sorted(partial.rglob("*")):  # a folder sorts before what it holds
            dst = out / src.relative_to(partial)
            if src.is_dir():
                dst.mkdir(parents=True, exist_ok=True)
            else:
                os.replace(src, dst)
        for folder in sorted(partial.rglob("*"), reverse=True):  # only empty folders are left
            folder.rmdir()
        partial.rmdir()
    except OSError as exc:
        raise GcsError(f"cannot move {partial} into {out}: {exc.strerror or exc}") from exc


def write_bytes(path: Path | str, data: bytes) -> None:
    """Write `data` to `path` whole: via a temporary file renamed over it."""
    with replacing(path) as temp, temp.open("wb") as fh:
        fh.write(data)


def write_text(path: Path | str, text: str) -> None:
    """Write `text` (UTF-8) to `path` whole: via a temporary file renamed over it."""
    write_bytes(path, text.encode("utf-8"))


def _remove(path: Path) -> None:
    with suppress(OSError):
        path.unlink()
