"""Reduced-basis tolerance study (issue 22): a 1000-sample Monte Carlo of the nine-cell cavity
with ``--method reduced``, offline phase included; the full method on 20 of its samples; the
reduced frequencies and statics against their truth on 50 (statics: ``--statics-samples``).

The study samples the wall thickness normal(2.8, 0.05) mm, Young's modulus normal(104.9, 2) GPa,
density normal(8570, 50) kg/m³, both beam-pipe lengths normal(120, 1.5) mm and the right end
mass uniform(0, 1) kg; outputs ``lowest`` (all four supports), ``stiffness`` and ``tuning``.
Printed:

- the offline phase (snapshots, basis sizes, Chebyshev points, interpolation errors, seconds);
- the sweep of ``--samples`` samples on ``--workers`` workers (``cavityrom sweep --method
  reduced``): its wall time, and with the offline phase (target: 1000 samples in 600 s);
- the rows' methods (reduced, or full where an estimate exceeded the tolerance) and estimates;
- the full method on ``--full-samples`` of the samples (``cavityrom sweep --method full``'s task,
  one process), and the per-sample ratio full / reduced (target >= 10);
- on ``--accuracy-samples`` samples, the reduced frequencies against the truth (a full solve on
  the same moved mesh): the largest error against the tolerance, and the effectivities
  estimate / error (minimum, median, maximum) of the modes whose error is above the truth's own
  precision (:data:`TRUTH_FLOOR`); on ``--statics-samples`` the stiffness and df/dL against the
  detuning stage's figures on the moved mesh, with their estimates.

Usage: ``python bench/bench_rb.py [--samples N] [--full-samples N] [--accuracy-samples N]
[--statics-samples N] [--small]`` (``--small``: one cell on a 2.8 mm mesh).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

SAMPLED = ["geometry.wall_thickness_mm=normal(2.8,0.05)",
           "material.youngs_modulus_gpa=normal(104.9,2)",
           "material.density_kg_m3=normal(8570,50)",
           "geometry.beam_pipe_length_mm[0]=normal(120,1.5)",
           "geometry.beam_pipe_length_mm[1]=normal(120,1.5)",
           "geometry.end_mass_kg[1]=uniform(0,1)"]
OUTPUTS = ("lowest", "stiffness", "tuning")
TRUTH_FLOOR = 1e-9


def _frequencies(modal) -> dict:
    return {(m.bc, m.harmonic, m.index): m.frequency_hz for m in modal.modes
            if m.family != "rigid"}


def _spread(x) -> str:
    x = np.asarray(x, dtype=float)
    return f"min {x.min():.3g}, median {np.median(x):.3g}, max {x.max():.3g}" if x.size else "none"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--full-samples", type=int, default=20)
    parser.add_argument("--accuracy-samples", type=int, default=50)
    parser.add_argument("--statics-samples", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tolerance", type=float, default=1e-6)
    parser.add_argument("--small", action="store_true")
    args = parser.parse_args()

    from threadpoolctl import threadpool_limits

    from cavityrom import load_config
    from cavityrom.rb.model import truncated
    from cavityrom.rb.statics import truth_statics
    from cavityrom.sweep import SweepSpec, parse_sample, prepare, reduced_model, run_sweep
    from cavityrom.sweep.task import evaluate

    base = load_config(overrides=["geometry.cells=1", "mesh.size_mm=2.8"] if args.small else [])
    spec = SweepSpec(distributions=tuple(parse_sample(s) for s in SAMPLED), samples=args.samples,
                     seed=1, outputs=OUTPUTS)
    points = prepare(spec, base, OUTPUTS)
    print(f"study: {len(points)} samples of {len(SAMPLED)} keys, outputs {', '.join(OUTPUTS)}, "
          f"{'one cell' if args.small else 'nine cells'}, tolerance {args.tolerance:g}")

    t = time.perf_counter()
    model = reduced_model(spec, base, args.tolerance)
    offline = time.perf_counter() - t
    print(f"offline: {offline:.1f} s; {len(model.snapshots)} snapshots (full solves), basis per "
          f"(support, harmonic) {min(model.basis_sizes.values())}-{max(model.basis_sizes.values())}; "
          f"Chebyshev points {({k: int(v.size) for k, v in model.affine.points.items()})}; "
          f"{len(model.affine.volume)} volume terms; interpolation error of the frequencies "
          f"{max(model.floor.values()) / 2:.2e}; static basis {model.statics.size}, floors "
          f"stiffness {model.statics.floor['stiffness']:.2e}, df/dL {model.statics.floor['tuning']:.2e}")

    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        study = run_sweep(spec, base, Path(tmp) / "reduced", workers=args.workers, figures=False,
                          method="reduced", rb_tolerance=args.tolerance, model=model)
        sweep = time.perf_counter() - t
    rows = [study.records[p.hash] for p in study.points]
    methods = [r["method"] for r in rows]
    elapsed = np.array([r["elapsed_s"] for r in rows if r["method"] == "reduced"])
    estimates = np.array([r["error_estimate"] for r in rows if r.get("error_estimate") is not None])
    total = offline + sweep
    print(f"sweep of {len(rows)} samples on {args.workers} workers: {sweep:.1f} s; with the offline "
          f"phase {total:.1f} s ({total / 60:.1f} min; target 600 s for 1000 samples)")
    print(f"rows: {methods.count('reduced')} reduced, {methods.count('full')} full, "
          f"{sum(r['error'] is not None for r in rows)} failed; per-sample time of a reduced row "
          f"{_spread(elapsed)} s; row estimates {_spread(estimates)}")

    with threadpool_limits(1):
        full = []
        for p in points[:args.full_samples]:
            t = time.perf_counter()
            evaluate(p.config.to_dict(), OUTPUTS)
            full.append(time.perf_counter() - t)
    per_reduced = float(np.mean(elapsed)) if elapsed.size else float("nan")
    print(f"full method: {np.mean(full):.2f} s per sample on {len(full)} samples (one process); "
          f"full / reduced per sample = {np.mean(full) / per_reduced:.0f} (target >= 10)")

    errors, effect, worst_est = [], [], 0.0
    with threadpool_limits(1):
        for p in points[:args.accuracy_samples]:
            sol = model.solve(p.config, enrich=False)
            truth = truncated(model.truth(p.config), model.count)
            fr, ft = _frequencies(sol.modal), _frequencies(truth)
            est = {(m.bc, m.harmonic, m.index): e for (bc, h), es in sol.estimates.items()
                   for m, e in zip(sol.modal.select(bc=bc, harmonic=h), es)}
            for key, f in ft.items():
                err = abs(fr[key] / f - 1)
                errors.append(err)
                worst_est = max(worst_est, est[key])
                if err > TRUTH_FLOOR:
                    effect.append(est[key] / err)
        print(f"accuracy on {args.accuracy_samples} samples ({len(errors)} frequencies): largest "
              f"|error| {max(errors):.2e}, largest estimate {worst_est:.2e} (tolerance "
              f"{args.tolerance:g}); effectivity estimate/error over {len(effect)} modes with "
              f"error > {TRUTH_FLOOR:g}: {_spread(effect)}; below 1: {sum(e < 1 for e in effect)}")
        rf_cache: dict = {}
        sk, st = [], []
        for p in points[:args.statics_samples]:
            red = model.solve_statics(p.config)
            _, k, tu = truth_statics(model, p.config, rf_cache)
            sk.append((abs(red.axial_stiffness_n_per_m / k - 1), red.estimates["stiffness"]))
            st.append((abs(red.tuning_sensitivity_hz_per_m / tu - 1), red.estimates["tuning"]))
        for name, pairs in (("stiffness", sk), ("df/dL", st)):
            e = np.array(pairs)
            print(f"statics on {len(pairs)} samples, {name}: largest |error| {e[:, 0].max():.2e}, "
                  f"estimates {_spread(e[:, 1])}; estimate >= error on {int(np.sum(e[:, 1] >= e[:, 0]))}")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main()
