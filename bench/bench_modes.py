"""Benchmark of the FE modal stage on the default TESLA nine-cell cavity (issue 14).

Prints, at the configured mesh (``mesh.size_mm``, 1.4 mm by default, 54 117 unknowns):

1. **The Table 2 set** (4 supports x n = 0, 1 x 12 elastic modes), assembly + eigen solves,
   wall and CPU seconds, median of ``--repeat`` runs (target <= 1.5 s wall on 2 cores), against
   the peers on the same mesh, each with the largest relative frequency difference:
   - always the plain scikit-fem pattern: per harmonic ``asm`` of the reference weak forms
     (:mod:`cavityrom.fem.forms`) and per support
     ``solve(*condense(K, M, D=D), solver=solver_eigen_scipy_sym(sigma=σ, k=k))``
     (target: cavityrom >= 5x faster);
   - DOLFINx + SLEPc (``bench/dolfinx_peer.py``, in its own interpreter) when its optional
     environment is installed: the same ``mesh.msh`` (P2 geometry), the same Fourier-harmonic
     weak forms written in UFL, the same quadrature (degree 4), Krylov-Schur shift-and-invert at
     the same σ with a direct Cholesky factor, timed per solver (``--dolfinx-solvers``, default
     MUMPS and PETSc's own Cholesky after RCM); the ratio is taken against the fastest
     (target: cavityrom <= 0.3x DOLFINx). The frequency difference is a cross-check of the
     physics (two codes, one weak form); the difference between DOLFINx's own solvers is printed
     beside it as the round-off floor of the low modes.

     The optional environment (Python >= 3.12; the wheel bundles PETSc, SLEPc, MUMPS, and uses
     the ``mpich`` wheel; FFCx needs a C compiler for its JIT)::

         pyenv install 3.12        # or any CPython >= 3.12
         ~/.pyenv/versions/3.12.*/bin/python -m venv ~/.venvs/cavityrom-dolfinx
         ~/.venvs/cavityrom-dolfinx/bin/pip install -r bench/requirements-dolfinx.txt
         # (= dolfinx-solver-real==0.11.0.post0 meshio)

     The interpreter is ``--dolfinx-python``, else ``$CAVITYROM_DOLFINX_PYTHON``, else
     ``~/.venvs/cavityrom-dolfinx/bin/python`` if it exists, else this interpreter if it imports
     ``dolfinx``; none of them: the line says so. ``UCX_TLS=self,sm,tcp`` is set for it
     unless already set (MPICH's UCX transport complains without it in a container).
2. **``cavityrom modes --harmonics 0,1 --count 12``**, the whole command in a fresh
   interpreter (imports, Gmsh, solves, files and figures), wall seconds (target <= 5 s).
3. mesh convergence: the first 10 frequencies of every support and harmonic at 2h, h, h/2,
   the largest change from h to h/2 (must be < 0.1 %), the observed order p and the
   Richardson estimate f_∞ = f_{h/2} + (f_{h/2} − f_h)/(2^p − 1) (skip with ``--quick``);
4. the CalculiX peer (CAX8, n = 0, same geometry; see ``ccx_peer.py``): frequencies within
   0.2 % and both times side by side (skipped when ``ccx`` is not installed).

The CPU time is printed next to the wall time: on a shared machine the wall time of a
2-thread run is only meaningful when the other core is idle (the load average is printed).

Usage: ``python bench/bench_modes.py [--quick] [--no-ccx] [--repeat N] [--no-peer]
[--dolfinx-python PATH | --no-dolfinx] [--dolfinx-solvers mumps,petsc:rcm] [--dolfinx-np P]``
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from cavityrom.config import SUPPORTS, default_config
from cavityrom.fem import compute_modes
from cavityrom.fem.supports import CLAMPED_BOUNDARIES, rigid_mode_count
from cavityrom.fem.system import FourierOperators
from cavityrom.geometry import build_geometry, mesh_geometry

#: the shift of every solve, σ = −(2π · 1 Hz)², as cavityrom's default ``shift_hz = −1``
SIGMA = -(2 * np.pi * 1.0) ** 2
#: where the optional DOLFINx environment is looked for (see the module docstring)
DOLFINX_VENV_PYTHON = os.path.expanduser("~/.venvs/cavityrom-dolfinx/bin/python")
HERE = os.path.dirname(os.path.abspath(__file__))


def _clock(fn):
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def cavityrom_table2(mesh, facets, material, count: int):
    """FourierOperators once (every harmonic), then the 8 (harmonic, support) solves."""
    ops, t_asm, c_asm = _clock(lambda: FourierOperators(mesh, facets, material))
    res, t_eig, c_eig = _clock(lambda: compute_modes(mesh, facets, material, [0, 1], SUPPORTS,
                                                     count, operators=ops))
    freqs = {(bc, n): np.array([m.frequency_hz for m in res.select(bc=bc, harmonic=n)])
             for bc in SUPPORTS for n in (0, 1)}
    return freqs, (t_asm, c_asm), (t_eig, c_eig)


def skfem_table2(mesh, facets, material, count: int):
    """The plain scikit-fem pattern: asm per harmonic, condense + eigsh(sigma) per support."""
    from skfem import asm, condense, solve, solver_eigen_scipy_sym

    from cavityrom.fem.forms import mass_form, stiffness_form
    from cavityrom.fem.system import HarmonicSystem, harmonic_basis

    freqs = {}
    t_asm = c_asm = t_eig = c_eig = 0.0
    for n in (0, 1):
        def assemble():
            basis = harmonic_basis(mesh)
            return (basis, asm(stiffness_form(n, material.youngs_modulus_pa,
                                              material.poisson_ratio), basis),
                    asm(mass_form(n, material.density_kg_m3), basis))
        (basis, K, M), t, c = _clock(assemble)
        t_asm, c_asm = t_asm + t, c_asm + c
        dofs = HarmonicSystem(n, basis, K, M, facets)
        for bc in SUPPORTS:
            k = count + rigid_mode_count(bc, n)
            D = dofs.clamped_dofs(bc)
            solver = solver_eigen_scipy_sym(sigma=SIGMA, k=k)
            if D.size:
                (lam, _), t, c = _clock(lambda: solve(*condense(K, M, D=D), solver=solver))
            else:
                (lam, _), t, c = _clock(lambda: solve(K, M, solver=solver))
            t_eig, c_eig = t_eig + t, c_eig + c
            f = np.sqrt(np.clip(np.sort(lam), 0, None)) / (2 * np.pi)
            f[:rigid_mode_count(bc, n)] = 0.0
            freqs[(bc, n)] = f
    return freqs, (t_asm, c_asm), (t_eig, c_eig)


def _max_rel_diff(a: dict, b: dict) -> float:
    worst = 0.0
    for key, fa in a.items():
        fb = b[key]
        m = fa > 0
        worst = max(worst, float(np.max(np.abs(fb[m] / fa[m] - 1))))
    return worst


def dolfinx_python(option: str | None) -> str | None:
    """The interpreter of the DOLFINx peer: option, env var, the default venv, or this one."""
    for candidate in (option, os.environ.get("CAVITYROM_DOLFINX_PYTHON")):
        if candidate:
            return candidate
    if os.path.exists(DOLFINX_VENV_PYTHON):
        return DOLFINX_VENV_PYTHON
    return sys.executable if importlib.util.find_spec("dolfinx") is not None else None


def dolfinx_table2(cmesh, material, count: int, repeat: int, python: str,
                   solvers: list[str], nproc: int = 1) -> dict:
    """Run ``dolfinx_peer.py`` on this mesh (written as ``mesh.msh``) in its own interpreter.

    The job names the supports' clamped boundaries and rigid-mode counts from cavityrom's own
    tables, so the peer repeats none of them. Returns the peer's JSON result; raises
    ``RuntimeError`` with the last line of its stderr if it fails.
    """
    with tempfile.TemporaryDirectory() as tmp:
        msh = cmesh.save(os.path.join(tmp, "mesh.msh"))
        job = {
            "mesh": str(msh), "youngs_modulus_pa": material.youngs_modulus_pa,
            "poisson_ratio": material.poisson_ratio, "density_kg_m3": material.density_kg_m3,
            "harmonics": [0, 1], "count": count, "repeat": repeat, "sigma": SIGMA,
            "tol": 1e-11, "solvers": solvers, "quadrature_degree": 4,
            "supports": {bc: {"clamped": list(CLAMPED_BOUNDARIES[bc]),
                              "rigid": {str(n): rigid_mode_count(bc, n) for n in (0, 1)}}
                         for bc in SUPPORTS},
        }
        job_path, out_path = os.path.join(tmp, "job.json"), os.path.join(tmp, "result.json")
        with open(job_path, "w", encoding="utf-8") as fh:
            json.dump(job, fh)
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
        env.setdefault("UCX_TLS", "self,sm,tcp")
        cmd = [python, os.path.join(HERE, "dolfinx_peer.py"), job_path, "--out", out_path]
        if nproc > 1:
            cmd = [os.path.join(os.path.dirname(python), "mpiexec"), "-n", str(nproc)] + cmd
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if proc.returncode != 0 or not os.path.exists(out_path):
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"exit code {proc.returncode}: {last}")
        with open(out_path, encoding="utf-8") as fh:
            return json.load(fh)


def _dolfinx_freqs(run: dict) -> dict:
    return {(bc, n): np.array(run["frequencies_hz"][f"{bc}/{n}"]) for bc in SUPPORTS
            for n in (0, 1)}


def print_dolfinx(result: dict, freqs: dict, asm: list[float], solves: list[float]) -> None:
    """DOLFINx's lines: every solver, the ratio to the fastest, and the frequency agreement."""
    runs = result["solvers"]
    print(f"  DOLFINx {result['dolfinx']} + PETSc {result['petsc']} / SLEPc {result['slepc']}, "
          f"{result['mpi_size']} MPI process(es), {result['unknowns_per_harmonic']} unknowns per "
          f"harmonic, P2 geometry, quadrature degree {result['quadrature_degree']}, tol "
          f"{result['tol']:.0e} (JIT {result['jit_s']:.2f} s and mesh {result['mesh_s']:.2f} s "
          f"not counted), median of {result['repeat']}:")
    for name, run in runs.items():
        total = result["assembly_s"] + run["solves_s"]
        print(f"    {name:10s}: assembly {result['assembly_s']:5.2f} s (cpu "
              f"{result['assembly_cpu_s']:.2f}), eigen solves {run['solves_s']:5.2f} s (cpu "
              f"{run['solves_cpu_s']:.2f}), TOTAL {total:5.2f} s wall [Krylov-Schur, sinvert, "
              f"preonly + Cholesky]")
    best = min(runs, key=lambda name: runs[name]["solves_s"])
    ours = asm[0] + solves[0]
    theirs = result["assembly_s"] + runs[best]["solves_s"]
    theirs_cpu = result["assembly_cpu_s"] + runs[best]["solves_cpu_s"]
    print(f"  cavityrom / DOLFINx ({best}): total {ours / theirs:.2f}x wall (target <= 0.3x), "
          f"{(asm[1] + solves[1]) / theirs_cpu:.2f}x cpu; assembly {asm[0] / result['assembly_s']:.2f}x, "
          f"solves {solves[0] / runs[best]['solves_s']:.2f}x")
    diffs = {name: _max_rel_diff(_dolfinx_freqs(run), freqs) for name, run in runs.items()}
    print("  largest frequency difference cavityrom vs DOLFINx (relative): "
          + ", ".join(f"{d:.1e} ({name})" for name, d in diffs.items()))
    if len(runs) > 1:
        names = list(runs)
        ref = _dolfinx_freqs(runs[names[0]])
        floor = max(_max_rel_diff(ref, _dolfinx_freqs(runs[name])) for name in names[1:])
        print(f"  between DOLFINx's own solvers (round-off floor of the low modes): {floor:.1e}")


def timing(cfg, size_mm: float, count: int, repeat: int, peer: bool,
           dolfinx: str | None = None, dolfinx_solvers: tuple[str, ...] = ("mumps", "petsc:rcm"),
           dolfinx_np: int = 1) -> None:
    """The Table 2 set, cavityrom against the peers, median of ``repeat`` runs."""
    cmesh, t_mesh, _ = _clock(lambda: mesh_geometry(build_geometry(cfg.geometry), size_mm))
    mesh, facets = cmesh.to_skfem()
    print(f"== Table 2 set: default cavity, mesh {size_mm} mm: {cmesh.n_elements} triangle6, "
          f"{cmesh.n_nodes} nodes, {3 * cmesh.n_nodes} unknowns per harmonic; 4 supports x "
          f"n = 0, 1 x {count} elastic modes (geometry + Gmsh {t_mesh:.2f} s, not counted)")
    runs = [cavityrom_table2(mesh, facets, cfg.material, count) for _ in range(repeat)]
    freqs = runs[0][0]
    med = {part: [float(np.median([r[i][j] for r in runs])) for j in (0, 1)]
           for i, part in ((1, "assembly"), (2, "solves"))}
    total = med["assembly"][0] + med["solves"][0]
    print(f"  cavityrom : assembly {med['assembly'][0]:5.2f} s (cpu {med['assembly'][1]:.2f}), "
          f"eigen solves {med['solves'][0]:5.2f} s (cpu {med['solves'][1]:.2f}), "
          f"TOTAL {total:5.2f} s wall (target <= 1.5 s), median of {repeat}")
    if peer:
        pf, pa, pe = skfem_table2(mesh, facets, cfg.material, count)
        peer_total = pa[0] + pe[0]
        print(f"  scikit-fem: assembly {pa[0]:5.2f} s (cpu {pa[1]:.2f}), eigen solves "
              f"{pe[0]:5.2f} s (cpu {pe[1]:.2f}), TOTAL {peer_total:5.2f} s wall "
              f"[asm + condense + solver_eigen_scipy_sym(sigma)]")
        print(f"  speed-up over plain scikit-fem: {peer_total / total:.1f}x (target >= 5x); "
              f"largest frequency difference {_max_rel_diff(pf, freqs):.1e} (relative)")
    if dolfinx is None:
        print("  DOLFINx + SLEPc: no interpreter with dolfinx found (--dolfinx-python, "
              "$CAVITYROM_DOLFINX_PYTHON or ~/.venvs/cavityrom-dolfinx), skipped; see the docstring for "
              "its optional environment")
    else:
        try:
            result = dolfinx_table2(cmesh, cfg.material, count, repeat, dolfinx,
                                    list(dolfinx_solvers), dolfinx_np)
        except (OSError, RuntimeError) as exc:
            print(f"  DOLFINx + SLEPc: {dolfinx} failed, skipped ({exc})")
        else:
            print_dolfinx(result, freqs, med["assembly"], med["solves"])
    print(f"  (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")


def modes_command(count: int = 12) -> None:
    """``cavityrom modes --harmonics 0,1 --count 12`` in a fresh interpreter, wall seconds."""
    with tempfile.TemporaryDirectory() as tmp:
        # --no-cache: the command computes (a stage cache of an earlier run would serve it)
        cmd = [sys.executable, "-m", "cavityrom.cli", "modes", "--harmonics", "0,1", "--count",
               str(count), "--out", tmp, "--quiet", "--no-cache"]
        t = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - t
        summary = open(os.path.join(tmp, "summary.md"), encoding="utf-8").read()
    timing = summary.split("| step | time (s) |", 1)[1].split("\n\n", 1)[0]   # the stage's timing table
    steps = [line for line in timing.splitlines() if line.startswith("| ") and "---" not in line]
    print(f"== cavityrom modes --harmonics 0,1 --count {count}: {wall:.2f} s wall, whole command "
          f"(target <= 5 s; load average {os.getloadavg()[0]:.1f})")
    for line in steps:
        print("    " + line)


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
    parser.add_argument("--repeat", type=int, default=3, help="runs of the Table 2 set (median)")
    parser.add_argument("--no-peer", action="store_true", help="skip the plain scikit-fem peer")
    parser.add_argument("--dolfinx-python", default=None,
                        help="interpreter of the DOLFINx + SLEPc peer (default: "
                             "$CAVITYROM_DOLFINX_PYTHON, else ~/.venvs/cavityrom-dolfinx/bin/python)")
    parser.add_argument("--no-dolfinx", action="store_true", help="skip the DOLFINx peer")
    parser.add_argument("--dolfinx-solvers", default="mumps,petsc:rcm",
                        help="comma-separated factor packages[:ordering] of the peer's "
                             "shift-invert (mumps, petsc:rcm, petsc:nd, superlu_dist)")
    parser.add_argument("--dolfinx-np", type=int, default=1,
                        help="MPI processes of the DOLFINx peer (mpiexec of its venv)")
    parser.add_argument("--quick", action="store_true", help="skip the convergence study")
    parser.add_argument("--no-ccx", action="store_true", help="skip CalculiX")
    parser.add_argument("--ccx-all", action="store_true",
                        help="CalculiX for fixed-free, mid-fixed and fixed-fixed (default: fixed-free)")
    args = parser.parse_args()
    cfg = default_config()
    size = args.size_mm or cfg.mesh.size_mm
    dolfinx = None if args.no_dolfinx else dolfinx_python(args.dolfinx_python)
    timing(cfg, size, args.count, args.repeat, not args.no_peer, dolfinx,
           tuple(args.dolfinx_solvers.split(",")), args.dolfinx_np)
    modes_command(args.count)
    if not args.quick:
        convergence(cfg, size)
    if not args.no_ccx:
        calculix(cfg, size, args.count, args.ccx_all)


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main()
