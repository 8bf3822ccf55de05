"""Real permission errors in tests, also when the tests run as root (as in a container).

Root ignores file permissions, so under root `as_nobody` makes nobody the effective user for
its body and root again after, and `open_folder` gives a folder nobody can reach (pytest's own
temporary folders are root's alone). Modules the body needs must be imported before: the
interpreter may live where nobody cannot read.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

NOBODY = 65534


@contextmanager
def as_nobody() -> Iterator[None]:
    if os.geteuid() != 0:
        yield
        return
    os.seteuid(NOBODY)
    try:
        yield
    finally:
        os.seteuid(0)


@contextmanager
def open_folder() -> Iterator[Path]:
    """A fresh folder every user may enter (mode 755), removed after."""
    path = Path(tempfile.mkdtemp(prefix="uavgcs-perm-"))
    path.chmod(0o755)
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)
