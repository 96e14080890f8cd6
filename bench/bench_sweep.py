"""Sweep throughput: samples per minute with 1 and with 2 LocalCluster workers.

Runs the same grid (one-cell cavity, coarse mesh, distinct wall thicknesses so every sample
meshes) into a fresh folder with ``workers=1`` and ``workers=2`` and prints samples per minute,
timed from the first submission to the last row (cluster start-up apart), and the speed-up.
Target on the 2-core machine: 2 workers >= 1.6x one.

Usage: ``python bench/bench_sweep.py [--samples N] [--full]`` (``--full``: the nine-cell TESLA
cavity at the default mesh, a few minutes per sample on one core).
"""

from __future__ import annotations

import argparse
import logging
import re
import tempfile
import time
from pathlib import Path

from cavityrom import load_config
from cavityrom.sweep import SweepSpec, parse_vary, run_sweep


class _Times(logging.Handler):
    """Time of the first and the last progress line (rows) of a sweep."""

    def __init__(self):
        super().__init__()
        self.start = self.end = None

    def emit(self, record):
        msg = record.getMessage()
        if re.search(r"local cluster of \d+ workers", msg):
            self.start = time.perf_counter()
        if "samples computed" in msg and self.end is None:
            self.end = time.perf_counter()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--full", action="store_true")
    args = parser.parse_args()
    overrides = [] if args.full else ["geometry.cells=1", "mesh.size_mm=2.8", "modes.count=6"]
    base = load_config(overrides=overrides)
    spec = SweepSpec(axes=(parse_vary(f"geometry.wall_thickness_mm=2.6:3.0:{args.samples}"),),
                     outputs=("lowest", "mass"))
    logger = logging.getLogger("cavityrom.sweep")
    logger.setLevel(logging.INFO)
    rates = {}
    for workers in (1, 2):
        times = _Times()
        logger.addHandler(times)
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            run_sweep(spec, base, Path(tmp) / "out", workers=workers, figures=False)
            total = time.perf_counter() - t
        logger.removeHandler(times)
        work = times.end - times.start
        rates[workers] = 60 * args.samples / work
        print(f"{workers} worker(s): {args.samples} samples in {work:.1f} s after cluster start "
              f"({total:.1f} s in all): {rates[workers]:.1f} samples/min")
    print(f"speed-up with 2 workers: {rates[2] / rates[1]:.2f}x (target >= 1.6x)")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main()
