"""Progress through :mod:`logging`: the library logs, the command line shows.

Every module logs to ``logging.getLogger(__name__)``; :func:`timed` logs the start and the
duration of a step. ``import cavityrom`` installs only a :class:`logging.NullHandler`, so a
script is silent unless it configures logging; :func:`install_cli_handler` is what the
``cavityrom`` command uses (one line per message on stderr, with the elapsed time).

Examples
--------
>>> import logging
>>> log = logging.getLogger("cavityrom.example")
>>> with timed(log, "meshing"):
...     pass
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["timed", "install_cli_handler", "quiet_solves", "PER_SOLVE_LOGGERS"]

#: loggers whose per-solve messages (meshing, assembly, eigen solves) a command that runs many
#: solves keeps quiet (calibrate; a reduced study's offline phase): one line per step instead
PER_SOLVE_LOGGERS = ("cavityrom.geometry", "cavityrom.fem", "cavityrom.compare")

_PACKAGE_LOGGER = logging.getLogger("cavityrom")


@contextmanager
def timed(logger: logging.Logger, message: str) -> Iterator[None]:
    """Log ``message ...`` at the start and ``message: done in T s`` at the end (INFO)."""
    t = time.perf_counter()
    logger.info("%s ...", message)
    yield
    logger.info("%s: done in %.2f s", message, time.perf_counter() - t)


class _ElapsedFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"[{record.relativeCreated / 1000:7.1f} s] {record.getMessage()}"


def install_cli_handler(quiet: bool = False) -> logging.Handler:
    """Show the package's progress on stderr (INFO; WARNING and up with ``quiet``)."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_ElapsedFormatter())
    _PACKAGE_LOGGER.addHandler(handler)
    _PACKAGE_LOGGER.setLevel(logging.WARNING if quiet else logging.INFO)
    return handler


@contextmanager
def quiet_solves() -> Iterator[None]:
    """Keep the :data:`PER_SOLVE_LOGGERS` at WARNING inside the block (a command's choice)."""
    saved = {name: logging.getLogger(name).level for name in PER_SOLVE_LOGGERS}
    for name in PER_SOLVE_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)
    try:
        yield
    finally:
        for name, level in saved.items():
            logging.getLogger(name).setLevel(level)
