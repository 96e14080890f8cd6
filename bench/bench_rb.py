"""Reduced-basis tolerance study (issue 22): offline cost, online cost per sample, the full/reduced
ratio, and the accuracy and effectivity of the error estimates.

The study samples the nine-cell TESLA cavity's wall thickness normal(2.8, 0.05) mm, Young's
modulus normal(104.9, 2) GPa, density normal(8570, 50) kg/m³, both beam-pipe lengths
normal(120, 1.5) mm and the right end mass uniform(0, 1) kg, outputs ``lowest`` (all four
supports). Printed:

- the offline phase (snapshots, basis sizes, seconds);
- the online seconds per sample of ``--samples`` samples (one process, BLAS single-threaded) and
  the wall time a 1000-sample study would take on ``--workers`` workers, offline included
  (target: 10 minutes on the 2-core machine);
- the full method on ``--full-samples`` of them (a fresh Gmsh mesh and the modes stage, as
  ``cavityrom sweep --method full`` runs each sample) and the per-sample ratio full / reduced
  (target >= 10);
- on ``--accuracy-samples`` samples, the reduced frequencies against the truth (a full solve on
  the same moved mesh): the largest error against the tolerance, and the effectivities
  estimate / error (minimum, median, maximum) of the modes whose error is above the truth's
  own precision (1e-9); and the difference between the moved mesh and a fresh Gmsh mesh of the
  same sample (discretisation, not reduction).

Usage: ``python bench/bench_rb.py [--samples N] [--full-samples N] [--accuracy-samples N]
[--small]`` (``--small``: one cell on a 2.8 mm mesh).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

SAMPLED = ["geometry.wall_thickness_mm=normal(2.8,0.05)",
           "material.youngs_modulus_gpa=normal(104.9,2)",
           "material.density_kg_m3=normal(8570,50)",
           "geometry.beam_pipe_length_mm[0]=normal(120,1.5)",
           "geometry.beam_pipe_length_mm[1]=normal(120,1.5)",
           "geometry.end_mass_kg[1]=uniform(0,1)"]
TRUTH_FLOOR = 1e-9


def _frequencies(modal) -> dict:
    return {(m.bc, m.harmonic, m.index): m.frequency_hz for m in modal.modes
            if m.family != "rigid"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--full-samples", type=int, default=20)
    parser.add_argument("--accuracy-samples", type=int, default=50)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tolerance", type=float, default=1e-6)
    parser.add_argument("--training", type=int, default=8)
    parser.add_argument("--max-snapshots", type=int, default=6)
    parser.add_argument("--small", action="store_true")
    args = parser.parse_args()

    from cavityrom import load_config
    from cavityrom.fem import solve
    from cavityrom.geometry import build
    from cavityrom.rb.model import truncated
    from cavityrom.sweep import SweepSpec, parse_sample, prepare, reduced_model

    base = load_config(overrides=["geometry.cells=1", "mesh.size_mm=2.8"] if args.small else [])
    n = max(args.samples, args.full_samples, args.accuracy_samples)
    spec = SweepSpec(distributions=tuple(parse_sample(s) for s in SAMPLED), samples=n, seed=1,
                     outputs=("lowest",))
    points = prepare(spec, base, ("lowest",))
    with threadpool_limits(1):
        t = time.perf_counter()
        model = reduced_model(spec, base, args.tolerance, training=args.training,
                              max_snapshots=args.max_snapshots)
        offline = time.perf_counter() - t
        print(f"offline: {len(model.snapshots)} snapshots, basis per (support, harmonic) "
              f"{max(model.basis_sizes.values())}, {offline:.1f} s")
        online, methods = [], []
        for p in points[:args.samples]:
            t = time.perf_counter()
            sol = model.solve(p.config)
            online.append(time.perf_counter() - t)
            methods.append(sol.method)
        per = float(np.mean(online))
        study = offline + 1000 * per / args.workers
        print(f"online: {per:.2f} s per sample (median {np.median(online):.2f}, "
              f"{methods.count('full')} of {len(methods)} solved in full by enrichment)")
        print(f"a 1000-sample study on {args.workers} workers: about {study:.0f} s "
              f"({study / 60:.1f} min) with the offline phase (target 600 s)")
        full = []
        for p in points[:args.full_samples]:
            t = time.perf_counter()
            solve(build(p.config), p.config)
            full.append(time.perf_counter() - t)
        ratio = float(np.mean(full)) / per
        print(f"full method: {np.mean(full):.2f} s per sample on {len(full)} samples; "
              f"full / reduced = {ratio:.1f} (target >= 10)")
        errors, effect, mesh_diff = [], [], []
        for p in points[:args.accuracy_samples]:
            sol = model.solve(p.config, enrich=False)
            truth = truncated(model.truth(p.config), model.count)
            fr, ft = _frequencies(sol.modal), _frequencies(truth)
            est = {(m.bc, m.harmonic, m.index): e for (bc, h), es in sol.estimates.items()
                   for m, e in zip(sol.modal.select(bc=bc, harmonic=h), es)}
            for key, f in ft.items():
                err = abs(fr[key] / f - 1)
                errors.append(err)
                if err > TRUTH_FLOOR:
                    effect.append(est[key] / err)
        for p in points[:min(3, args.accuracy_samples)]:
            fresh = _frequencies(solve(build(p.config), p.config))
            moved = _frequencies(truncated(model.truth(p.config), model.count))
            mesh_diff += [abs(moved[k] / f - 1) for k, f in fresh.items() if k in moved]
        effect = np.array(effect)
        print(f"accuracy on {args.accuracy_samples} samples: largest |error| {max(errors):.2e} "
              f"(tolerance {args.tolerance:g}); effectivity estimate/error over {effect.size} "
              f"modes: min {effect.min():.2f}, median {np.median(effect):.2f}, "
              f"max {effect.max():.2e}" if effect.size else "no error above the truth floor")
        print(f"moved mesh vs fresh Gmsh mesh (discretisation, not reduction): largest "
              f"relative difference {max(mesh_diff):.2e} over {len(mesh_diff)} modes")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main()
