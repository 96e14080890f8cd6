"""Time `cavityrom run` on the built-in TESLA cavity, stage by stage, cold and warm.

Usage: ``python bench/bench_run.py [--set KEY=VALUE ...]``. Prints the wall time of each stage of
a cold run (nothing reusable), then of a warm rerun (every stage reused from its files).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from cavityrom import load_config
from cavityrom.pipeline import run_pipeline


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    config = load_config(overrides=args.set)
    print(f"cores: {os.cpu_count()}, config hash {config.digest()}")
    with tempfile.TemporaryDirectory() as tmp:
        for label in ("cold", "warm"):
            t0 = time.perf_counter()
            result = run_pipeline(config, tmp)
            total = time.perf_counter() - t0
            print(f"\n{label} run: {total:.1f} s")
            for r in result.records:
                print(f"  {r.name:<9} {'reused' if r.reused else 'computed':<9} {r.elapsed_s:7.1f} s")


if __name__ == "__main__":
    main()
