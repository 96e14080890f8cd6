"""Benchmark of the detuning stage on the default TESLA cavity (target: <= 10 s on 2 cores).

Prints the stage time with its breakdown (wall integrals, factorisations, static solves,
per-mode coefficients, the Slater re-solve check of the stage) and, for reference, the time of
the upstream artifacts it reuses (geometry, rf, the fem stage's n = 0 assembly and modes).

Run: ``python bench/bench_detuning.py [--count K]``.
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=12, help="modes per harmonic and support (default 12)")
    args = parser.parse_args()
    import cavityrom as cr

    cfg = cr.load_config(overrides=[f"modes.count={args.count}"])
    t = time.perf_counter()
    cav = cr.geometry.build(cfg)
    t_geom = time.perf_counter() - t
    t = time.perf_counter()
    rf = cr.rf.analyse(cav, cfg)
    t_rf = time.perf_counter() - t
    t = time.perf_counter()
    modes = cr.fem.solve(cav, cfg)
    t_modes = time.perf_counter() - t
    t = time.perf_counter()
    result = cr.detuning.analyse(modes, rf, cfg)
    t_stage = time.perf_counter() - t
    print(f"upstream (not part of the stage): geometry {t_geom:.1f} s, rf {t_rf:.1f} s, modes {t_modes:.1f} s")
    print(f"detuning stage (compute): {t_stage:.2f} s  (target <= 10 s)")
    for k, v in result.timings_s.items():
        print(f"  {k:<34} {v:7.2f} s")
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        cr.detuning.save_outputs(result, d)
        print(f"detuning stage (files and figures): {time.perf_counter() - t:.2f} s")
    kl = result.lorentz_coefficient_hz_per_mv_m2
    print(f"k = {result.axial_stiffness_n_per_m * 1e-6:.3f} kN/mm, df/dL = "
          f"{result.tuning_sensitivity_hz_per_m * 1e-6:.1f} kHz/mm, K_L = {kl['both-clamped']:.3f} / "
          f"{kl['one-free']:.3f} Hz/(MV/m)^2, df/dp = {result.pressure_sensitivity_hz_per_mbar:.3f} Hz/mbar")


if __name__ == "__main__":
    main()
