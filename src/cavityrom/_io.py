"""Safe file output: every file is written to a temporary name in its folder, then renamed.

A run that is killed or fails half-way therefore never leaves a half-written file under the
final name, and never overwrites a good result with a partial one.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

# read once: os.umask can only be read by setting it, which would race with writer threads
_UMASK = os.umask(0o022)
os.umask(_UMASK)

__all__ = ["atomic_path", "partial_files", "write_text", "write_json", "read_json", "to_jsonable", "save_figure",
           "MAX_JSON_BYTES", "NPZ_ERRORS"]

#: what reading a damaged ``.npz`` raises (zip, deflate or array format errors): a loader
#: turns these into an InputError naming the file
NPZ_ERRORS = (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error)


#: what :func:`atomic_path` puts before the suffix of its temporary file's name
_PARTIAL = ".tmp"


def partial_files(folder: str | Path, suffix: str) -> list[Path]:
    """The temporary files of :func:`atomic_path` for names ending in ``suffix`` in ``folder``:
    writes in progress, or the remains of a process killed during one (sorted)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.glob(f".*{_PARTIAL}{suffix}") if p.is_file())


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` only if the block succeeds.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "x.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "x.txt").read_text()
    'hello'
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f"{_PARTIAL}{path.suffix}",
                                dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; results are ordinary readable files
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, tuples and Paths to plain JSON types (recursively).

    JSON has no NaN or infinity: a non-finite float becomes ``null`` (strict JSON, readable by
    any parser; :func:`write_json` refuses anything else that is not JSON).
    """
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, complex):
        return {"re": to_jsonable(obj.real), "im": to_jsonable(obj.imag)}
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented strict JSON, atomically (numpy types converted, non-finite
    numbers as ``null``)."""
    return write_text(path, json.dumps(to_jsonable(data), indent=2, allow_nan=False) + "\n")


#: Largest JSON file read (bytes): a ROM of the largest allowed size is well below 10 MB.
MAX_JSON_BYTES = 200_000_000


def read_json(path: str | Path, max_bytes: int = MAX_JSON_BYTES) -> Any:
    """Read a JSON file strictly: UTF-8, standard JSON, at most ``max_bytes``.

    A missing, oversized, non-UTF-8, malformed or overflowing file (an integer of more than 4300
    digits, nesting too deep) raises :class:`~cavityrom.errors.InputError` naming the file.
    ``NaN``/``Infinity`` literals are read as floats; the readers of each schema refuse them.
    """
    from .errors import InputError

    path = Path(path)
    if not path.exists():
        raise InputError(str(path), "no such file")
    if not path.is_file():
        raise InputError(str(path), "is not a file")
    size = path.stat().st_size
    if size > max_bytes:
        raise InputError(str(path), f"is {size / 1e6:.3g} MB, larger than any file of this kind "
                                    f"(at most {max_bytes / 1e6:g} MB)")
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(str(path), f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                                    f"{exc.start}): not a cavityrom JSON file") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"is not valid JSON (truncated or corrupted?): {exc}") from None
    except (ValueError, RecursionError) as exc:  # huge integers, absurd nesting
        raise InputError(str(path), f"holds a value that cannot be read: {exc}") from None


def save_figure(fig, path: str | Path, dpi: int = 130) -> Path:
    """Save a matplotlib figure as PNG atomically (a figure of :mod:`cavityrom._layout`: no
    pyplot, nothing to close)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return path
