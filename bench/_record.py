"""Keep what a benchmark prints, for the documentation.

With ``$CAVITYROM_BENCH_RECORD`` set to a folder, a benchmark run under :func:`recorded` writes
everything it prints to ``<folder>/<script>.txt`` as well, after a header with the command, the
date, the commit and the machine. The docs' verification and speed pages include those files
verbatim (``docs/_data/bench/``), so their tables are the benchmarks' own output:

    CAVITYROM_BENCH_RECORD=docs/_data/bench python bench/bench_rf.py
"""

from __future__ import annotations

import contextlib
import datetime
import io
import os
import platform
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

ENV = "CAVITYROM_BENCH_RECORD"


class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, text: str) -> int:
        for s in self.streams:
            s.write(text)
        return len(text)

    def flush(self) -> None:
        for s in self.streams:
            s.flush()


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


@contextlib.contextmanager
def recorded(script: str) -> Iterator[None]:
    """Tee standard output into ``$CAVITYROM_BENCH_RECORD/<script stem>.txt`` (unset: nothing)."""
    folder = os.environ.get(ENV)
    if not folder:
        yield
        return
    buffer = io.StringIO()
    old = sys.stdout
    sys.stdout = _Tee(old, buffer)
    try:
        yield
    finally:
        sys.stdout = old
    name = Path(script).stem
    header = (f"$ python bench/{name}.py {' '.join(sys.argv[1:])}".rstrip() + "\n"
              f"# {datetime.date.today().isoformat()}, commit {_commit()}, {platform.machine()}, "
              f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end, "
              f"Python {platform.python_version()}\n\n")
    Path(folder).mkdir(parents=True, exist_ok=True)
    (Path(folder) / f"{name}.txt").write_text(header + buffer.getvalue(), encoding="utf-8")
