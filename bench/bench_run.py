"""Time the whole ``cavityrom run`` command on the built-in TESLA cavity, now and before a change.

Usage::

    python bench/bench_run.py                      # this tree, cold then warm, default and serial
    python bench/bench_run.py --executor default   # the default executor only
    python bench/bench_run.py --before d352ad2     # ... and the same command at a git revision
    python bench/bench_run.py --set mesh.size_mm=2.8
    python bench/bench_run.py --repeat 3           # median and range of 3 cold runs

Each figure is wall seconds and, beside it, the CPU seconds of the command and its child
processes (the run uses the second core: stage files, figures and side stages in children).
This tree is timed with its default executor (local processes, :mod:`cavityrom.executor`) and
with the serial one (``use(SerialExecutor())`` around the same command: no child process, one
thread per solve loop); a revision given with ``--before`` with its default only. The machine may
be shared: the load average is printed, and ``--repeat`` gives the median and range.

Each run is the real command in a fresh process (interpreter, imports, every stage, figures and
report), timed by wall clock, with a stage cache of its own (so a cold run is cold); the warm rerun
reuses every stage from its files. With
``--before REV`` the revision is checked out into a temporary git worktree and run the same way,
so the two figures come from one machine in one session; the ratio is printed. ``d352ad2`` is the
last commit before the stage-protocol redesign (issue 10). The stage breakdown comes from the
command's own timing summary.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


#: the command under the serial executor (this tree only: older revisions have no executor)
SERIAL = ("import sys\nfrom cavityrom.cli import main\n"
          "from cavityrom.executor import SerialExecutor, use\n"
          "with use(SerialExecutor()):\n    sys.exit(main(sys.argv[1:]))")


def _time_run(src: Path, out: Path, sets: list[str],
              serial: bool = False) -> tuple[float, float, str]:
    entry = ["-c", SERIAL] if serial else ["-m", "cavityrom.cli"]
    cmd = [sys.executable, *entry, "run", "--out", str(out)]
    for item in sets:
        cmd += ["--set", item]
    # a cache of its own beside each output folder: a cold run finds no stage of another run
    env = {**os.environ, "PYTHONPATH": str(src),
           "CAVITYROM_CACHE": str(out.parent / f"cache-{out.name}")}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f"run failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    match = list(re.finditer(r"timings[^\n]*:\n", proc.stderr))
    table = proc.stderr[match[-1].start():] if match else ""
    return elapsed, cpu, table.rstrip()


def _report(label: str, src: Path, sets: list[str], repeat: int = 1,
            serial: bool = False) -> float:
    colds, cpus = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            cold, cpu, stages = _time_run(src, Path(tmp) / f"out{i}", sets, serial)
            colds.append(cold)
            cpus.append(cpu)
        warm, _, _ = _time_run(src, Path(tmp) / "out0", sets, serial)
    cold = float(statistics.median(colds))
    spread = f" (median of {repeat}: {min(colds):.1f}..{max(colds):.1f} s)" if repeat > 1 else ""
    print(f"\n{label}: cold {cold:.1f} s{spread}, CPU {statistics.median(cpus):.1f} s, warm rerun "
          f"{warm:.1f} s (whole command, wall)")
    print(stages)
    return cold


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--before", metavar="REV", help="also time this git revision")
    parser.add_argument("--repeat", type=int, default=1, help="cold runs of each tree (median)")
    parser.add_argument("--executor", choices=("both", "default", "serial"), default="both",
                        help="executors of this tree to time (default: both)")
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    now = serial = None
    if args.executor != "serial":
        now = _report("this tree, default executor", ROOT / "src", args.set, args.repeat)
    if args.executor != "default":
        serial = _report("this tree, serial executor", ROOT / "src", args.set, args.repeat,
                         serial=True)
    if now and serial:
        print(f"\ndefault / serial: {now / serial:.2f} (below 1 = the default executor is faster); "
              f"load average now {os.getloadavg()[0]:.2f}")
    now = now or serial
    if args.before:
        with tempfile.TemporaryDirectory() as tmp:
            wt = Path(tmp) / "before"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(wt),
                            args.before], check=True, capture_output=True)
            try:
                then = _report(f"revision {args.before}", wt / "src", args.set, args.repeat)
            finally:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)],
                               capture_output=True)
        print(f"\nthis tree / {args.before}: {now / then:.2f} (below 1 = faster now)")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main()
