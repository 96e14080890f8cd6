"""Output folders: validated before any work, locked while a command writes into them.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp()) / "out"
>>> with output_lock(check_out_dir(d)):
...     pass
>>> check_out_dir("")
Traceback (most recent call last):
...
cavityrom.errors.InputError: --out: must name a folder, got an empty string
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from collections.abc import Iterator
from pathlib import Path

from .errors import InputError

__all__ = ["check_out_dir", "output_lock", "LOCK_NAME"]

#: the lock file inside a folder that a command writes into
LOCK_NAME = ".cavityrom.lock"


def check_out_dir(out: str | Path | None, parameter: str = "--out") -> Path:
    """``out`` as a Path if it can be an output folder: not empty, not an existing file, not
    under a file. Nothing is created (a command makes the folder once its work has succeeded)."""
    if out is None or str(out).strip() == "":
        raise InputError(parameter, "must name a folder, got an empty string")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise InputError(parameter, f"{path} exists and is not a folder")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(parameter, f"{path} lies under {parent}, which is a file")
            break
    return path


@contextlib.contextmanager
def output_lock(out: Path, parameter: str = "--out") -> Iterator[None]:
    """Hold an exclusive lock on the folder ``out``; refuse at once if another run holds it."""
    out.mkdir(parents=True, exist_ok=True)
    fh = open(out / LOCK_NAME, "a+", encoding="utf-8")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            raise InputError(parameter, f"{out} is in use by another cavityrom run ({holder}); "
                                        "wait for it to finish or choose another folder") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()}, since {time.strftime('%Y-%m-%d %H:%M:%S')}")
        fh.flush()
        yield
    finally:
        fh.close()  # closing releases the lock


