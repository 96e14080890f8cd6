"""Progress messages on stderr for long work (meshing, eigen solves, sweeps)."""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from collections.abc import Iterator

__all__ = ["progress", "step", "set_quiet"]

_QUIET = False
_T0 = time.perf_counter()


def set_quiet(quiet: bool) -> None:
    """Silence (or re-enable) progress messages."""
    global _QUIET
    _QUIET = quiet


def progress(message: str) -> None:
    """Print one progress line with the elapsed time, to stderr."""
    if not _QUIET:
        print(f"[{time.perf_counter() - _T0:7.1f} s] {message}", file=sys.stderr, flush=True)


@contextmanager
def step(message: str) -> Iterator[None]:
    """Report the start and the duration of a step.

    Examples
    --------
    >>> set_quiet(True)
    >>> with step("meshing"):
    ...     pass
    """
    t = time.perf_counter()
    progress(f"{message} ...")
    yield
    progress(f"{message}: done in {time.perf_counter() - t:.2f} s")
