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
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from .errors import InputError

__all__ = ["check_out_dir", "check_writable", "output_lock", "LOCK_NAME", "PATH_MARGIN"]

#: the lock file inside a folder that a command writes into
LOCK_NAME = ".cavityrom.lock"


#: bytes kept free below the system's path limit for the files a command writes inside ``--out``
#: (``samples/<hash>.json``, a stage folder, the temporary name of an atomic write)
PATH_MARGIN = 128


def _limits(existing: Path) -> tuple[int, int]:
    """(longest file name, longest path) in bytes on the file system holding ``existing``."""
    limits = []
    for name, default in (("PC_NAME_MAX", 255), ("PC_PATH_MAX", 4096)):
        try:
            limits.append(int(os.pathconf(existing, name)))
        except (OSError, ValueError, AttributeError):  # pragma: no cover - not POSIX
            limits.append(default)
    return limits[0], limits[1]


def _exists(path: Path) -> bool:
    """``path.exists()`` that is False, not an error, for a name too long to look up."""
    try:
        os.stat(path)
    except (OSError, ValueError):
        return False
    return True


def check_writable(folder: Path, path: Path, parameter: str = "--out") -> None:
    """Refuse ``path`` unless a folder can be created (and removed again) in ``folder``.

    Permission bits are not enough (``root`` ignores them; a read-only mount, ``/proc`` or an
    immutable folder refuse even ``root``): a probe folder is made and removed at once.

    Parameters
    ----------
    folder : Path
        The existing folder the output folder ``path`` is (or will be made) in.
    path : Path
        The output folder, named in the message.
    parameter : str
        The option named in the message.

    Raises
    ------
    InputError
        Naming ``parameter`` and the reason the file system gave.
    """
    try:
        probe = tempfile.mkdtemp(prefix=".cavityrom-probe-", dir=folder)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise InputError(parameter, f"{path}: cannot write into {folder} ({reason}); "
                                    "choose a folder you can write to") from None
    os.rmdir(probe)


def check_out_dir(out: str | Path | None, parameter: str = "--out") -> Path:
    """``out`` as a Path if it can be an output folder.

    It must be named (not empty), not be an existing file nor lie under one, have names within
    the file system's limits (a component of at most ``NAME_MAX`` bytes, the whole path
    :data:`PATH_MARGIN` bytes below ``PATH_MAX``) and lie where this process can create files
    (:func:`check_writable`). Nothing is left behind (a command makes the folder once its work
    has succeeded).

    Parameters
    ----------
    out : str or Path
        The ``--out`` folder.
    parameter : str
        The option named in a refusal.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Naming ``parameter``, with what is wrong and what is allowed.
    """
    if out is None or str(out).strip() == "":
        raise InputError(parameter, "must name a folder, got an empty string")
    if "\0" in str(out):
        raise InputError(parameter, "must not contain a NUL character")
    path = Path(out)
    existing = next((p for p in (path, *path.parents) if _exists(p)), Path("."))
    if existing == path and not path.is_dir():
        raise InputError(parameter, f"{path} exists and is not a folder")
    if not existing.is_dir():
        raise InputError(parameter, f"{path} lies under {existing}, which is a file")
    name_max, path_max = _limits(existing)
    for part in path.parts:
        size = len(os.fsencode(part))
        if size > name_max:
            raise InputError(parameter, f"the name {part[:40]}... is {size} bytes long; a file "
                                        f"name may have at most {name_max} bytes here")
    size = len(os.fsencode(os.path.abspath(path)))
    if size > path_max - PATH_MARGIN:
        raise InputError(parameter, f"the path is {size} bytes long; at most "
                                    f"{path_max - PATH_MARGIN} bytes (PATH_MAX {path_max} less "
                                    f"{PATH_MARGIN} for the files inside) are allowed")
    check_writable(existing, path, parameter)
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


