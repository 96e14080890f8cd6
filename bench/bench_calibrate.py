"""Calibration cost: the issue's synthetic case against one `cavityrom modes` call.

Targets: the first 6 distinct elastic modes of fixed-free and mid-fixed computed by cavityrom at
wall thickness 3.1 mm and E = 112 GPa. ``cavityrom calibrate --vary geometry.wall_thickness_mm
--vary material.youngs_modulus_gpa`` from the defaults (2.8 mm, 104.9 GPa), as a subprocess, is
timed against ``cavityrom modes --no-figures`` of the same cavity (also a subprocess: both pay
the imports). Prints the time, the iterations, the model evaluations and what they cost (FE
solves, Gmsh meshes, moved meshes), the time per iteration and per FE solve, the ratio to the
modes call (issue 16: within 20x), and the recovered values. ``--workers N`` runs the
calibration a second time with the Jacobian's solves on a Dask LocalCluster of N workers.
Last, ``--method reduced`` (issue 22: a certified reduced-basis model of the bounds, offline phase
included, corrected onto the full model by a fresh-mesh solve at each fitted point), with its
time against the serial full calibration (target: at most a fifth) and the difference of the
recovered values.

Usage: ``python bench/bench_calibrate.py [--small] [--workers 2]`` (``--small``: one cell on a
2.8 mm mesh, seconds instead of minutes).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TRUE = {"geometry.wall_thickness_mm": 3.1, "material.youngs_modulus_gpa": 112.0}
SUPPORTS = ["fixed-free", "mid-fixed"]
_CACHE = tempfile.mkdtemp(prefix="bench-calibrate-cache-")


def _cli(args: list[str]) -> float:
    """Seconds of one `cavityrom ...` subprocess (which must succeed)."""
    t = time.perf_counter()
    # a stage cache of its own: a cache of earlier runs would serve the targets' modes command
    subprocess.run([sys.executable, "-m", "cavityrom.cli", *args, "--quiet"], check=True,
                   env=dict(os.environ, MPLBACKEND="Agg", CAVITYROM_CACHE=_CACHE))
    return time.perf_counter() - t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", action="store_true")
    parser.add_argument("--workers", type=int, default=0)
    args = parser.parse_args()
    from cavityrom import load_config
    from cavityrom.calibrate import evaluate

    base = (["geometry.cells=1", "mesh.size_mm=2.8"] if args.small else []) + [
        f'modes.supports=["{SUPPORTS[0]}", "{SUPPORTS[1]}"]']
    true = load_config(overrides=base + [f"{k}={v}" for k, v in TRUE.items()])
    listing, _ = evaluate(true.to_dict(), SUPPORTS)
    sets = sum((["--set", s] for s in base), [])
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "targets.csv"
        rows = [f"{bc},{e[0]!r}" for bc in SUPPORTS for e in [e for e in listing[bc] if e[4] == 0][:6]]
        csv.write_text("support,frequency_hz\n" + "\n".join(rows) + "\n", encoding="utf-8")
        t_modes = _cli(["modes", "--no-figures", "--out", f"{tmp}/modes", *sets])
        print(f"cavityrom modes ({'one cell, 2.8 mm' if args.small else 'TESLA, default mesh'}, "
              f"supports {', '.join(SUPPORTS)}, harmonics 0, 1): {t_modes:.1f} s")
        times, found = {}, {}
        runs = [(0, "full")] + ([(args.workers, "full")] if args.workers else []) + [(0, "reduced")]
        for workers, method in runs:
            out = f"{tmp}/cal{workers}{method}"
            extra = (["--workers", str(workers)] if workers else []) + ["--method", method]
            t = _cli(["calibrate", "--targets", str(csv), "--vary", "geometry.wall_thickness_mm",
                      "--vary", "material.youngs_modulus_gpa", "--out", out, *sets, *extra])
            data = json.loads(Path(out, "calibration.json").read_text(encoding="utf-8"))
            w, it = data["work"], data["jacobian_evaluations"]
            label = (f"{workers} Dask workers" if workers else "serial") + f", {method}"
            times[(workers, method)] = t
            found[(workers, method)] = {p["key"]: p["value"] for p in data["parameters"]}
            print(f"cavityrom calibrate ({label}): {t:.1f} s = {t / t_modes:.1f} x the modes call; "
                  f"{it} iterations, {data['function_evaluations']} residual evaluations, "
                  f"{w['evaluations']} model evaluations: {w['solves']} FE solves, "
                  f"{w['meshes']} Gmsh meshes, {w['morphs']} moved meshes")
            if "corrections" in w:
                print(f"  {w['corrections']} corrections onto the full model (one fresh-mesh solve "
                      f"each; largest |f_full/f_reduced - 1| {w['correction_max']:.2e}), "
                      f"{w['reduced']} reduced evaluations, largest estimate "
                      f"{w['error_estimate_max']:.2e}")
            print(f"  {data['elapsed_s'] / it:.2f} s per iteration, "
                  f"{data['elapsed_s'] / max(w['solves'], 1):.2f} s per FE solve (fit alone "
                  f"{data['elapsed_s']:.1f} s)")
            for p in data["parameters"]:
                err = p["value"] / TRUE[p["key"]] - 1
                print(f"  {p['key']}: {p['value']:.6g} (true {TRUE[p['key']]:g}, error {err:+.1e}, "
                      f"standard error {p['standard_error']:.2g})")
        full, red = times[(0, "full")], times[(0, "reduced")]
        print(f"reduced / full calibration time: {red:.1f} s / {full:.1f} s = {red / full:.2f} "
              f"(target <= 0.2)")
        for key in TRUE:
            a, b = found[(0, "full")][key], found[(0, "reduced")][key]
            print(f"  {key}: reduced {b:.9g}, full {a:.9g}, relative difference {b / a - 1:+.1e}")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main()
