"""Benchmark of the FE modal stage on the default TESLA nine-cell cavity.

Prints, at the configured mesh (``mesh.size_mm``, 1.4 mm by default):

1. unknowns per harmonic, assembly time per harmonic, eigen-solve time per support, and the
   total for the Table 2 set (4 supports x n = 0, 1 x 12 elastic modes; target < 10 s);
2. mesh convergence: the first 10 frequencies of every support and harmonic at 2h, h, h/2,
   the largest change from h to h/2 (must be < 0.1 %), the observed order p and the
   Richardson estimate f_∞ = f_{h/2} + (f_{h/2} − f_h)/(2^p − 1) (skip with ``--quick``);
3. the CalculiX peer (CAX8, n = 0, same geometry; see ``ccx_peer.py``): frequencies within
   0.2 % and both times side by side (skipped when ``ccx`` is not installed).

Usage: ``OMP_NUM_THREADS=1 python bench/bench_modes.py [--quick] [--ccx-all]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from cavityrom.config import SUPPORTS, default_config
from cavityrom.fem import assemble, compute_modes, solve_modes
from cavityrom.geometry import build_geometry, mesh_geometry


def timing(cfg, size_mm: float, count: int) -> None:
    """Wall-clock and CPU seconds (the CPU time is what a shared machine does not inflate)."""
    t = time.perf_counter()
    cmesh = mesh_geometry(build_geometry(cfg.geometry), size_mm)
    mesh, facets = cmesh.to_skfem()
    t_mesh = time.perf_counter() - t
    print(f"== timing: default cavity, mesh {size_mm} mm: {cmesh.n_elements} triangle6, "
          f"{cmesh.n_nodes} nodes (geometry + Gmsh {t_mesh:.2f} s, not in the total)")
    total = cpu_total = 0.0
    for n in (0, 1):
        t, c = time.perf_counter(), time.process_time()
        system = assemble(mesh, facets, cfg.material, n)
        t_asm, c_asm = time.perf_counter() - t, time.process_time() - c
        total += t_asm
        cpu_total += c_asm
        print(f"  n = {n}: {system.ndof} unknowns, assembly {t_asm:.2f} s (cpu {c_asm:.2f} s)")
        for bc in SUPPORTS:
            t, c = time.perf_counter(), time.process_time()
            sol = solve_modes(system, bc, count)
            t_eig, c_eig = time.perf_counter() - t, time.process_time() - c
            total += t_eig
            cpu_total += c_eig
            f = sol.frequencies_hz[~sol.rigid]
            print(f"    {bc:12s} eigen {t_eig:5.2f} s (cpu {c_eig:5.2f} s)  {count} modes "
                  f"{f[0]:8.3f} .. {f[-1]:8.3f} Hz  (max backward error {sol.residuals.max():.1e})")
    print(f"  TOTAL assembly + eigen, 4 supports x n = 0, 1 x {count} modes: {total:.2f} s wall, "
          f"{cpu_total:.2f} s cpu (target < 10 s; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores)")


def convergence(cfg, size_mm: float, keep: int = 10) -> None:
    sizes = (2 * size_mm, size_mm, size_mm / 2)
    print(f"== mesh convergence: sizes {sizes} mm, first {keep} elastic modes per support and harmonic")
    freq = {}
    geom = build_geometry(cfg.geometry)
    for h in sizes:
        mesh, facets = mesh_geometry(geom, h).to_skfem()
        t = time.perf_counter()
        res = compute_modes(mesh, facets, cfg.material, [0, 1], SUPPORTS, keep)
        for bc in SUPPORTS:
            for n in (0, 1):
                f = [m.frequency_hz for m in res.select(bc=bc, harmonic=n) if m.family != "rigid"]
                freq[(h, bc, n)] = np.array(f[:keep])
        print(f"  {h:5.2f} mm: {res.config['fe_mesh']['unknowns_per_harmonic']} unknowns, "
              f"{time.perf_counter() - t:.1f} s")
    worst = 0.0
    for bc in SUPPORTS:
        for n in (0, 1):
            f2h, fh, fh2 = (freq[(h, bc, n)] for h in sizes)
            change = np.abs(fh / fh2 - 1)
            worst = max(worst, change.max())
            with np.errstate(divide="ignore", invalid="ignore"):
                p = np.log2(np.abs((f2h - fh) / (fh - fh2)))
            p_mean = float(np.nanmedian(p))
            f_inf = fh2 + (fh2 - fh) / (2**p_mean - 1)
            print(f"  {bc:12s} n = {n}: max |f_h/f_h/2 − 1| = {change.max():.1e}, observed order "
                  f"p = {p_mean:.2f}, max |f_h/2/f_∞ − 1| = {np.max(np.abs(fh2 / f_inf - 1)):.1e}")
            print("      f_h/2  (Hz): " + " ".join(f"{v:9.3f}" for v in fh2))
            print("      f_∞    (Hz): " + " ".join(f"{v:9.3f}" for v in f_inf))
    print(f"  worst change h -> h/2 over all supports and harmonics: {worst:.1e} "
          f"({'<' if worst < 1e-3 else '>='} 0.1 %)")


def calculix(cfg, size_mm: float, count: int, all_supports: bool) -> None:
    import ccx_peer

    if ccx_peer.CCX is None:
        print("== CalculiX: ccx not installed (apt-get install calculix-ccx), skipped")
        return
    cmesh = mesh_geometry(build_geometry(cfg.geometry), size_mm)
    supports = ccx_peer.CCX_SUPPORTS if all_supports else ("fixed-free",)
    print(f"== CalculiX CAX8 peer, n = 0 r-z modes, {count} modes, our mesh {size_mm} mm "
          "(each triangle6 split into 3 quad8 for ccx)")
    for row in ccx_peer.compare(cmesh, cfg.material, count, supports):
        ok = "within" if row["max_rel_diff"] < 2e-3 else "NOT within"
        print(f"  {row['bc']:12s} max |Δf|/f = {row['max_rel_diff']:.1e} ({ok} 0.2 %)   "
              f"time: cavityrom {row['cavityrom_s']:.2f} s, ccx {row['ccx_s']:.2f} s")
        print("      cavityrom (Hz): " + " ".join(f"{v:9.3f}" for v in row["cavityrom_hz"]))
        print("      CalculiX  (Hz): " + " ".join(f"{v:9.3f}" for v in row["ccx_hz"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size-mm", type=float, default=None)
    parser.add_argument("--count", type=int, default=12)
    parser.add_argument("--quick", action="store_true", help="skip the convergence study")
    parser.add_argument("--no-ccx", action="store_true", help="skip CalculiX")
    parser.add_argument("--ccx-all", action="store_true",
                        help="CalculiX for fixed-free, mid-fixed and fixed-fixed (default: fixed-free)")
    args = parser.parse_args()
    cfg = default_config()
    size = args.size_mm or cfg.mesh.size_mm
    timing(cfg, size, args.count)
    if not args.quick:
        convergence(cfg, size)
    if not args.no_ccx:
        calculix(cfg, size, args.count, args.ccx_all)


if __name__ == "__main__":
    main()
