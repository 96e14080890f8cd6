"""Benchmark of the detuning stage on the default TESLA cavity (target: <= 10 s on 2 cores).

Prints the stage time with its breakdown (wall integrals, factorisations, static solves,
per-mode coefficients, the Slater re-solve check of the stage), its CPU time and the load of
the machine (a shared machine inflates the wall time), and, for reference, the time of the
upstream artifacts it reuses (geometry, rf, the fem stage's n = 0 assembly and modes). Then the
ROM's detuning output against the full FE harmonic response (Slater's vector as the FE output)
for the design ROM (``rom.bc``, ``rom.modes``), a fixed-free ROM of the same size and the
detuning plant of ``rom.bc`` (every driven mode up to ``control.spillover_fmax_hz``).

Run: ``python bench/bench_detuning.py [--count K]``.
"""

from __future__ import annotations

import argparse
import os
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
    t, c = time.perf_counter(), time.process_time()
    result = cr.detuning.analyse(modes, rf, cfg)
    t_stage, c_stage = time.perf_counter() - t, time.process_time() - c
    print(f"upstream (not part of the stage): geometry {t_geom:.1f} s, rf {t_rf:.1f} s, modes {t_modes:.1f} s")
    print(f"detuning stage (compute): {t_stage:.2f} s wall, {c_stage:.2f} s CPU  (target <= 10 s); "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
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
    from cavityrom.rom.check import check_detuning_response

    system = modes.system(0)
    roms = [(f"design ROM {bc}", cr.rom.reduce(modes, cfg, bc=bc, detuning=result))
            for bc in (cfg.rom.bc, "fixed-free")]
    t = time.perf_counter()
    plant = cr.rom.detuning_plant(modes, cfg, detuning=result)
    print(f"detuning plant of {plant.bc}: {plant.n_modes} driven modes up to "
          f"{plant.frequencies_hz.max():.0f} Hz ({time.perf_counter() - t:.1f} s)")
    roms.append((f"detuning plant {plant.bc}", plant))
    for name, rom in roms:
        t = time.perf_counter()
        chk = check_detuning_response(system, rom, result.g)
        f = chk["frequencies_hz"]
        print(f"ROM detuning row vs full FE ({name}, {rom.n_modes} modes): max error "
              f"{100 * chk['max_error']:.3f} % ({100 * chk['max_error_without_static_correction']:.1f} % "
              f"without static correction) at {f.size} frequencies {f.min():.0f}-{f.max():.0f} Hz, below the "
              f"first anti-resonance {chk['first_antiresonance_hz']:.1f} Hz; within 2 % up to "
              f"{chk['valid_up_to_hz']:.0f} Hz ({time.perf_counter() - t:.1f} s)")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main()
