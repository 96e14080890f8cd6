"""cavsim2d (NGSolve) peer of cavityrom's rf stage (issue 23), run by its own interpreter.

This script is *not* part of the cavityrom package and does not import it: it runs in the
optional cavsim2d environment (``python3 -m venv ~/.venvs/cavityrom-cavsim2d &&
~/.venvs/cavityrom-cavsim2d/bin/pip install cavsim2d``; tested with cavsim2d 0.1.1, NGSolve 6.2.2608),
which ``bench/bench_rf.py`` starts as a subprocess with a job file::

    ~/.venvs/cavityrom-cavsim2d/bin/python bench/cavsim2d_peer.py job.json [--out result.json]

The job (JSON, written by ``bench_rf.py`` from cavityrom's own config, so nothing here repeats
it):

``cells``
    number of cells N;
``mid_cell``, ``end_cell_left``, ``end_cell_right``
    half-cell parameters ``[A, B, a, b, Ri, L, Req]`` in mm (cavityrom's ``[geometry.*_cell]``);
``beam_pipe_radius_mm``, ``beam_pipe_length_mm``
    pipe radius and ``[left, right]`` lengths, mm;
``end_closure``
    ``"electric"`` or ``"magnetic"`` wall on the two pipe cuts (cavityrom's ``rf.end_closure``);
``mesh_h_mm``, ``mesh_p``
    cavsim2d's ``mesh_config`` (largest element, mm; HCurl order); its defaults are 20 and 3;
``n_modes``
    TM0 modes solved (default N: the passband);
``contour_ds_mm``
    spacing of the wall points returned for the contour check (default 0.5).

What it does, in cavsim2d's own API: ``EllipticalCavity(N, mid, end_left, end_right,
beampipe='both')`` in a temporary ``Study``, then ``Study.run_eigenmode`` with
``boundary_conditions`` ``'ee'`` (electric closure) or ``'mm'`` (magnetic),
``beampipe_length`` = the pipe length (m), ``n_modes`` and ``mesh_config``. cavsim2d builds the
contour as ``[end_left, mid x (2N - 2), end_right]`` half-cells (cell k = halves 2k, 2k + 1;
the same order as cavityrom), pipes of the end cells' iris radius, meshes the exact OCC face
with netgen (curved to order p + 1) and solves the HCurl(p) x H1(p + 1) axisymmetric Maxwell
eigenproblem with its PINVIT, gradient kernel projected out.

cavsim2d's conventions (read from ``cavsim2d/solvers/NGSolve/eigen_ngsolve.py``,
``evaluate_qois``):

- R/Q = |V|² / (ω U), V = |∫ E_z(0, z) exp(i ω z / c) dz| over the whole axis (pipes
  included), U the total stored energy: the linac/accelerator convention (≈ 1 kOhm for
  TESLA), the same as cavityrom's ``r_over_q_ohm``. The circuit convention V² / (2 ω U) is
  half of it; both are returned.
- G = Q_wall · R_s = ω U R_s / P_wall, P_wall = (R_s/2) ∮ |H|² dS over every ``PEC`` boundary
  (the pipe walls included, and the closed end caps when the closure is electric).
- Eacc = V / (2 N L_mid): its active length is N mid-cell lengths (2 · 57.7 mm · 9 =
  1038.6 mm for TESLA), not N λ/2; Epk/Eacc and Bpk/Eacc are returned both ways.
- Epk, Bpk = μ0 Hpk: maxima of |E| and |H| sampled densely along the ``PEC`` boundary.
- kcc = 2 (f_π − f_0)/(f_π + f_0) of the solved modes (π mode = mode N, f_0 = the lowest);
  cavsim2d has no dispersion fit, so the fit ``1/f_m² = a + b cos(mπ/N)`` (cavityrom's
  definition) is done here on cavsim2d's N frequencies.
- ff = min/max of the peaks of |E(0, z)| found by ``scipy.signal.find_peaks`` along the whole
  axis; the per-cell definition of cavityrom (the largest |E_z| between neighbouring iris
  planes) is computed here from cavsim2d's own axis samples (``Ez_0_abs.csv``).
- Boundary conditions: ``'e'`` retags the pipe cut ``PEC`` (n × E = 0, Dirichlet on the HCurl
  field, = cavityrom's natural "electric" closure); ``'m'`` leaves it ``PMC`` (natural
  condition, = cavityrom's H_phi = 0 "magnetic" closure). One pipe length serves both ends.

Output: one JSON object on stdout (or ``--out``): the figures above, the passband, the mesh,
the contour actually built (wall points, mm, z = 0 at the left pipe cut), a ``differences``
list (what of the job cavsim2d could not represent; empty when the contour is the job's), and
the wall and CPU seconds of ``run_eigenmode`` and of the whole script. Everything cavsim2d and
NGSolve print goes to stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import json
import math
import os
import sys
import tempfile
import time

T_START = time.perf_counter()
C_START = time.process_time()

C0 = 299792458.0


@contextlib.contextmanager
def stdout_to_stderr():
    """Send fd 1 (Python and C level: cavsim2d, NGSolve, netgen) to stderr; yield the real one."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        with os.fdopen(os.dup(saved), "w") as real:
            yield real
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def coupling_fit(freqs: list[float]) -> dict:
    """Least-squares ``1/f_m² = a + b cos(mπ/N)``; its f(0), f(π) and 2 (fπ − f0)/(fπ + f0)."""
    import numpy as np

    f = np.asarray(freqs, dtype=float)
    n = f.size
    phi = np.arange(1, n + 1) * np.pi / n
    A = np.column_stack([np.ones(n), np.cos(phi)])
    (a, b), *_ = np.linalg.lstsq(A, 1.0 / f**2, rcond=None)
    f0, fpi = 1.0 / math.sqrt(a + b), 1.0 / math.sqrt(a - b)
    return {"k_model": float(b / a), "f0_hz": f0, "fpi_hz": fpi,
            "cell_coupling": 2 * (fpi - f0) / (fpi + f0)}


def cell_flatness(z_m, ez_abs, irises_m) -> tuple[float, list[float]]:
    """min/max of the largest |E_z(0, z)| of each cell (between neighbouring iris planes)."""
    import numpy as np

    peaks = []
    for z0, z1 in zip(irises_m[:-1], irises_m[1:]):
        sel = (z_m >= z0) & (z_m <= z1)
        peaks.append(float(np.max(ez_abs[sel])))
    return min(peaks) / max(peaks), [p / max(peaks) for p in peaks]


def run(job: dict) -> dict:
    t0 = time.perf_counter()
    import cavsim2d  # noqa: F401  (the package first: it sets up NGSolve and gmsh)
    import ngsolve
    import numpy as np
    import pandas as pd
    from cavsim2d import EllipticalCavity, Study
    t_import = time.perf_counter() - t0

    n = int(job["cells"])
    mid, el, er = (list(map(float, job[k])) for k in ("mid_cell", "end_cell_left", "end_cell_right"))
    pipe_r = float(job["beam_pipe_radius_mm"])
    pipe_l = [float(v) for v in job["beam_pipe_length_mm"]]
    closure = job.get("end_closure", "electric")
    h, p = float(job.get("mesh_h_mm", 20.0)), int(job.get("mesh_p", 3))
    n_modes = int(job.get("n_modes") or n)

    differences = []
    # cavsim2d: one pipe length for both ends, pipe radius = the end cells' iris radius, one Req
    if abs(pipe_l[0] - pipe_l[1]) > 1e-12:
        differences.append(f"pipe lengths {pipe_l[0]:g} / {pipe_l[1]:g} mm: cavsim2d takes one "
                           f"beampipe_length for both ends; used {pipe_l[0]:g} mm at each")
    for name, cell in (("end_cell_left", el), ("end_cell_right", er)):
        if abs(cell[4] - pipe_r) > 1e-12:
            differences.append(f"pipe radius {pipe_r:g} mm: cavsim2d's pipe has the {name} iris "
                               f"radius Ri = {cell[4]:g} mm")
    if n >= 2 and not (abs(el[6] - mid[6]) < 1e-12 and abs(er[6] - mid[6]) < 1e-12):
        differences.append(f"Req: cavsim2d forces the mid-cell Req = {mid[6]:g} mm on every cell")
    bc = {"electric": "ee", "magnetic": "mm"}[closure]
    l_bp = pipe_l[0]
    beampipe = "both" if l_bp > 0 else "none"

    with tempfile.TemporaryDirectory(prefix="cavsim2d_peer_") as tmp:
        t0 = time.perf_counter()
        study = Study(tmp)
        cav = EllipticalCavity(n, mid, el, er, beampipe=beampipe, name="TESLA")
        study.add_cavity([cav], names=["TESLA"])
        t_geometry = time.perf_counter() - t0

        # the contour cavsim2d meshes (its Profile, before the end closures are tagged)
        prof = cav.profile(beampipe_length=l_bp * 1e-3)
        pts = np.array(prof.contour_points(float(job.get("contour_ds_mm", 0.5)) * 1e-3,
                                           skip=("AXI", "PMC")))
        z_left = float(np.min(pts[:, 0]))
        wall_mm = np.column_stack([pts[:, 1], pts[:, 0] - z_left]) * 1e3   # [r, z], z = 0 left

        config = {"processes": 1, "rerun": True, "boundary_conditions": bc,
                  "beampipe_length": l_bp * 1e-3, "n_modes": n_modes,
                  "mesh_config": {"h": h, "p": p}}
        t0, c0 = time.perf_counter(), time.process_time()
        study.run_eigenmode(config)
        t_solve, c_solve = time.perf_counter() - t0, time.process_time() - c0

        folder = cav.eigenmode.pol_folder(0)
        with open(os.path.join(folder, "qois_all_modes.json"), encoding="utf-8") as fh:
            all_modes = json.load(fh)
        with open(os.path.join(cav.eigenmode.folder, "run_log.json"), encoding="utf-8") as fh:
            run_log = json.load(fh)
        q = dict(cav.eigenmode.qois)
        axis = pd.read_csv(os.path.join(folder, "Ez_0_abs.csv"), sep="\t")
        z_axis = axis.iloc[:, 0].to_numpy() - z_left
        ez_axis = axis.iloc[:, 1].to_numpy()

    freqs_hz = [all_modes[str(i)]["freq [MHz]"] * 1e6 for i in range(len(all_modes))]
    passband = sorted(freqs_hz)[:n]
    pi_index = int(q["mode_of_interest"]) - 1
    f_pi = q["freq [MHz]"] * 1e6
    lam = C0 / f_pi
    v = q["Vacc [MV]"] * 1e6                      # in cavsim2d's field amplitude units
    epk, bpk_mt = q["Epk [MV/m]"] * 1e6, q["Bpk [mT]"]
    len_own = q["Normalization Length [mm]"] * 1e-3 * n    # 2 L_mid per cell
    len_nlam = n * lam / 2
    halves = [el[5]] + [mid[5]] * (2 * n - 2) + [er[5]]
    irises = [(pipe_l[0] + sum(halves[:2 * k])) * 1e-3 for k in range(n + 1)]
    ff_cells, cell_peaks = cell_flatness(z_axis, ez_axis, irises)
    fit = coupling_fit(passband)
    return {
        "cavsim2d": importlib.metadata.version("cavsim2d"),
        "ngsolve": ngsolve.__version__,
        "boundary_conditions": bc,
        "beampipe_length_mm": l_bp,
        "mesh": {"h_mm": h, "p": p, "geometry_order": p + 1,
                 "elements": q.get("No of Mesh Elements"), "dofs": q.get("No of DOFs")},
        "n_modes": n_modes,
        "differences": differences,
        "pi_mode_index": pi_index,
        "pi_mode_frequency_hz": f_pi,
        "lowest_mode_frequency_hz": passband[0],
        "passband_hz": passband,
        "all_modes_hz": freqs_hz,
        "cell_coupling_pi_0": q["kcc [%]"] / 100,          # cavsim2d's kcc
        "cell_coupling_fit": fit["cell_coupling"],          # fit done here, cavityrom's formula
        "coupling_fit": fit,
        "r_over_q_linac_ohm": q["R/Q [Ohm]"],               # V²/(ωU), cavsim2d's R/Q
        "r_over_q_circuit_ohm": q["R/Q [Ohm]"] / 2,         # V²/(2ωU)
        "geometry_factor_ohm": q["G [Ohm]"],
        "active_length_own_m": len_own,
        "active_length_n_lambda_half_m": len_nlam,
        "epk_over_eacc_own": q["Epk/Eacc []"],
        "bpk_over_eacc_own_mt_per_mv_m": q["Bpk/Eacc [mT/MV/m]"],
        "epk_over_eacc_n_lambda_half": epk * len_nlam / v,
        "bpk_over_eacc_n_lambda_half_mt_per_mv_m": bpk_mt * len_nlam / (v * 1e-6),
        "field_flatness_own": q["ff [%]"] / 100,
        "field_flatness_cells": ff_cells,
        "cell_peaks": cell_peaks,
        "contour_wall_mm": wall_mm.tolist(),
        "contour_length_mm": float(wall_mm[:, 1].max()),
        "timings_s": {"import": t_import, "geometry": t_geometry,
                      "run_eigenmode": t_solve, "run_eigenmode_cpu": c_solve,
                      "cavsim2d_solve_step": run_log.get("steps", {}).get("solve")},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("job", help="job JSON (see the module docstring)")
    parser.add_argument("--out", help="write the result JSON here (default: stdout)")
    args = parser.parse_args()
    with open(args.job, encoding="utf-8") as fh:
        job = json.load(fh)
    with stdout_to_stderr() as real_stdout:
        result = run(job)
        result["timings_s"]["total"] = time.perf_counter() - T_START
        result["timings_s"]["total_cpu"] = time.process_time() - C_START
        text = json.dumps(result, allow_nan=False)
        if args.out:
            with open(args.out, "w", encoding="utf-8") as fh:
                fh.write(text)
        else:
            real_stdout.write(text + "\n")
            real_stdout.flush()


if __name__ == "__main__":
    main()
