"""Benchmark of the ROM stage on the default TESLA cavity: build time and the full-FE check.

Prints unknowns, the time of the n = 0 assembly and eigen solve, of build_rom (including the
static solve), and of the direct harmonic solve per frequency (sparse LU in reverse
Cuthill-McKee order, the thin wall keeps the band narrow), for each support that can be actuated;
then the spillover model (all longitudinal modes up to control.spillover_fmax_hz): the Sturm count
that sizes its one eigen solve, and the whole build.

Run: ``OMP_NUM_THREADS=1 python bench/bench_rom.py [size_mm]``
"""

from __future__ import annotations

import sys
import time

import numpy as np

from cavityrom.config import default_config
from cavityrom.fem import assemble, solve_modes
from cavityrom.geometry import build_geometry, mesh_geometry
from cavityrom.rom import actuator_load_vector, build_rom, harmonic_response, sensor_row
from cavityrom.rom.build import elastic_modes_below


def main(size_mm: float) -> None:
    cfg = default_config()
    t = time.perf_counter()
    mesh, facets = mesh_geometry(build_geometry(cfg.geometry), size_mm).to_skfem()
    t_mesh = time.perf_counter() - t
    t = time.perf_counter()
    system = assemble(mesh, facets, cfg.material, harmonic=0)
    t_asm = time.perf_counter() - t
    print(f"mesh {size_mm} mm: {t_mesh:.2f} s; n = 0 unknowns {system.ndof}; assembly {t_asm:.2f} s")
    for bc in ("mid-fixed", "fixed-free", "free-free"):
        t = time.perf_counter()
        sol = solve_modes(system, bc, 40)
        t_eig = time.perf_counter() - t
        t = time.perf_counter()
        rom = build_rom(system, sol, bc=bc, modes=3)
        t_rom = time.perf_counter() - t
        freqs = np.geomspace(rom.frequencies_hz[0] / 10, rom.frequencies_hz[-1], 20)
        t = time.perf_counter()
        harmonic_response(system, bc, actuator_load_vector(system, bc), sensor_row(system), freqs,
                          mass_damping_per_s=1.0)
        t_h = (time.perf_counter() - t) / freqs.size
        print(f"{bc:10s}: eigsh 40 modes {t_eig:.2f} s, build_rom {t_rom:.2f} s, "
              f"harmonic solve {1e3 * t_h:.0f} ms/frequency (200 frequencies: {200 * t_h:.1f} s)")
    bc, fmax = cfg.rom.bc, cfg.control.spillover_fmax_hz
    t = time.perf_counter()
    n_below = elastic_modes_below(system, bc, 1.05 * fmax)
    t_count = time.perf_counter() - t
    t = time.perf_counter()
    full = build_rom(system, None, bc=bc, fmax_hz=fmax, static_correction=False)
    t_full = time.perf_counter() - t
    print(f"spillover model {bc} up to {fmax:g} Hz: Sturm count {n_below} modes in {t_count:.2f} s; "
          f"build_rom (count + one eigen solve) {t_full:.2f} s, {full.n_modes} longitudinal modes")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main(float(sys.argv[1]) if len(sys.argv) > 1 else default_config().mesh.size_mm)
