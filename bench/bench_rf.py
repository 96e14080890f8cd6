"""Benchmark: the rf stage on the default TESLA nine-cell cavity, with a time breakdown, and
against the peer code cavsim2d on the same contour.

1. Prints the time of each step -- geometry, vacuum mesh (gmsh), assembly (P2, K and M), eigen
   solve (passband, configured closure), solve of the pi mode with the other closure,
   post-processing (mode identification, fields, figures of merit), files (rf.json, fields.npz,
   fields.vtu), figures (4 PNG), summary -- the total (target <= 10 s on the 2-core machine),
   and the mesh size and main results for reference.
2. **cavsim2d** (NGSolve, ``pip install cavsim2d``, 0.1.x), when its interpreter is found:
   ``bench/cavsim2d_peer.py`` runs in that interpreter (cavityrom never imports cavsim2d) on a
   job written from the same config -- the 9 cells as distinct left end cell, mid cells and
   right end cell (half-cell ``[A, B, a, b, Ri, L, Req]``), the two beam pipes (radius and
   length), ``rf.end_closure`` (electric -> cavsim2d ``'ee'``, magnetic -> ``'mm'``) -- and
   solves the monopole passband (N modes) with cavsim2d's ``run_eigenmode``. Printed: a check
   that cavsim2d's contour is cavityrom's (largest distance of its wall points to cavityrom's
   contour, total length, pipe radius; anything cavsim2d cannot represent is listed), then a
   table with both codes' pi-mode and lowest passband frequencies, cell coupling
   (2 (f_pi - f_0)/(f_pi + f_0) of the solved modes, and of the fitted dispersion curve
   1/f_m^2 = a + b cos(m pi/N), cavityrom's ``cell_coupling``), R/Q in the linac convention
   V^2/(omega U) (both codes' own) and the circuit one V^2/(2 omega U), G, Epk/Eacc and
   Bpk/Eacc with Eacc over N lambda/2 (cavityrom's) and over 2 N L_mid (cavsim2d's), field
   flatness, the mesh, the relative difference (cavsim2d / cavityrom - 1) of every figure, and
   both wall times (cavityrom's rf analysis; cavsim2d's ``run_eigenmode`` and its whole process).

   The interpreter is ``--cavsim2d-python PATH``, else ``$CAVITYROM_CAVSIM2D_PYTHON``; a
   relative path is taken from the checkout, ``~`` is the user's home; neither given: a line
   says the comparison is skipped. The optional environment::

       python3 -m venv ~/venv-cavsim2d && ~/venv-cavsim2d/bin/pip install cavsim2d

   cavsim2d's mesh is its own (``--cavsim2d-mesh H,P``: largest element H mm, HCurl order P;
   default 20,3, cavsim2d's defaults); the two codes share the contour, not the mesh.

Usage::

    python bench/bench_rf.py [mesh_size_mm wall_mesh_size_mm]     (default: the config's)
                             [--cavsim2d-python PATH] [--cavsim2d-mesh H,P]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cavityrom._io import write_text
from cavityrom.config import default_config
from cavityrom.geometry import build_geometry
from cavityrom.rf import analyse_rf, summary_markdown, write_figures

HERE = Path(__file__).resolve().parent
CHECKOUT = HERE.parent
HALF_CELL_KEYS = ("A", "B", "a", "b", "Ri", "L", "Req")
C0 = 299792458.0


def cavsim2d_python(option: str | None) -> str | None:
    """The cavsim2d interpreter: the option, else ``$CAVITYROM_CAVSIM2D_PYTHON``, else None.

    ``~`` is the user's home; a relative path is taken from the checkout.
    """
    for candidate in (option, os.environ.get("CAVITYROM_CAVSIM2D_PYTHON")):
        if candidate:
            path = Path(candidate).expanduser()
            return str(path if path.is_absolute() else CHECKOUT / path)
    return None


def cavsim2d_job(gcfg, rf, mesh_h_mm: float, mesh_p: int) -> dict:
    """The peer's job (see ``cavsim2d_peer.py``) from cavityrom's geometry and rf config."""
    def cell(c):
        return [float(getattr(c, k)) for k in HALF_CELL_KEYS]

    return {"cells": gcfg.cells, "mid_cell": cell(gcfg.mid_cell),
            "end_cell_left": cell(gcfg.end_cell_left), "end_cell_right": cell(gcfg.end_cell_right),
            "beam_pipe_radius_mm": float(gcfg.beam_pipe_radius_mm),
            "beam_pipe_length_mm": [float(v) for v in gcfg.beam_pipe_length_mm],
            "end_closure": rf.end_closure, "mesh_h_mm": mesh_h_mm, "mesh_p": mesh_p,
            "n_modes": gcfg.cells, "contour_ds_mm": 0.5}


def run_cavsim2d(python: str, job: dict) -> dict:
    """Run ``cavsim2d_peer.py`` in ``python`` on ``job``; its JSON result (stdout).

    Raises ``RuntimeError`` with the last line of its stderr if it fails.
    """
    with tempfile.TemporaryDirectory() as tmp:
        job_path = os.path.join(tmp, "job.json")
        with open(job_path, "w", encoding="utf-8") as fh:
            json.dump(job, fh)
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
        env["MPLBACKEND"] = "Agg"
        proc = subprocess.run([python, str(HERE / "cavsim2d_peer.py"), job_path], env=env,
                              capture_output=True, text=True, cwd=tmp)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"exit code {proc.returncode}: {last}")
    return json.loads(lines[-1])


def _rel(ours, theirs) -> str:
    if ours is None or theirs is None:
        return ""
    return f"{theirs / ours - 1:+.2e}"


def compare_cavsim2d(geom, rf, result, t_rf: dict, python: str, mesh_h_mm: float,
                     mesh_p: int) -> None:
    """Run the peer on this config and print the contour check and the side-by-side table."""
    job = cavsim2d_job(geom.config, rf, mesh_h_mm, mesh_p)
    bc = {"electric": "ee", "magnetic": "mm"}[rf.end_closure]
    print(f"== cavsim2d peer ({python}): same contour, {geom.cells} cells, boundary_conditions "
          f"'{bc}' for rf.end_closure = {rf.end_closure}, mesh h = {mesh_h_mm:g} mm, p = {mesh_p}, "
          f"{geom.cells} modes; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    sys.stdout.flush()
    try:
        peer = run_cavsim2d(python, job)
    except (OSError, RuntimeError, ValueError) as exc:
        print(f"  cavsim2d peer failed, skipped: {exc}")
        return

    # the contour cavsim2d meshed against cavityrom's
    wall = np.asarray(peer["contour_wall_mm"]) * 1e-3          # [r, z] m, z = 0 at the left cut
    dist = geom.distance_to_inner(wall)
    r_pipe = [float(wall[0, 0]), float(wall[-1, 0])]
    print(f"  contour: {len(wall)} wall points of cavsim2d's profile, largest distance to "
          f"cavityrom's contour {dist.max() * 1e6:.1e} um; length {peer['contour_length_mm']:.3f} "
          f"vs {geom.total_length_mm:.3f} mm; pipe radius {r_pipe[0] * 1e3:g} / "
          f"{r_pipe[1] * 1e3:g} vs {geom.config.beam_pipe_radius_mm:g} mm; pipe length "
          f"{peer['beampipe_length_mm']:g} mm at each end vs "
          + " / ".join(f"{v:g}" for v in geom.config.beam_pipe_length_mm) + " mm")
    for line in peer["differences"] or ["none: cavsim2d represents this contour and closure exactly"]:
        print(f"  not representable in cavsim2d: {line}")

    n = geom.cells
    f_pi, f0 = result.pi_mode_frequency_hz, float(result.passband_hz[0])
    l_nlam = result.active_length_m
    l_own = peer["active_length_own_m"]                       # 2 N L_mid
    mhz = 1e-6
    rows = [
        ("pi-mode frequency (MHz)", f_pi * mhz, peer["pi_mode_frequency_hz"] * mhz, ".6f"),
        ("lowest passband mode f_0 (MHz)", f0 * mhz, peer["lowest_mode_frequency_hz"] * mhz, ".6f"),
        ("k_cc = 2(f_pi-f_0)/(f_pi+f_0), solved modes (%)", 100 * 2 * (f_pi - f0) / (f_pi + f0),
         100 * peer["cell_coupling_pi_0"], ".4f"),
        ("k_cc of the dispersion fit (%)",
         None if result.cell_coupling is None else 100 * result.cell_coupling,
         100 * peer["cell_coupling_fit"], ".4f"),
        ("R/Q = V^2/(wU), linac (Ohm)", result.r_over_q_ohm, peer["r_over_q_linac_ohm"], ".3f"),
        ("R/Q = V^2/(2wU), circuit (Ohm)", result.r_over_q_ohm / 2, peer["r_over_q_circuit_ohm"],
         ".3f"),
        ("G (Ohm)", result.geometry_factor_ohm, peer["geometry_factor_ohm"], ".3f"),
        ("Epk/Eacc, Eacc over N lambda/2", result.epk_over_eacc,
         peer["epk_over_eacc_n_lambda_half"], ".5f"),
        ("Epk/Eacc, Eacc over 2N L_mid", result.epk_over_eacc * l_own / l_nlam,
         peer["epk_over_eacc_own"], ".5f"),
        ("Bpk/Eacc (mT/(MV/m)), over N lambda/2", result.bpk_over_eacc_mt_per_mv_m,
         peer["bpk_over_eacc_n_lambda_half_mt_per_mv_m"], ".5f"),
        ("Bpk/Eacc (mT/(MV/m)), over 2N L_mid", result.bpk_over_eacc_mt_per_mv_m * l_own / l_nlam,
         peer["bpk_over_eacc_own_mt_per_mv_m"], ".5f"),
        ("field flatness, cell peaks (%)", 100 * result.field_flatness,
         100 * peer["field_flatness_cells"], ".3f"),
        ("field flatness, cavsim2d ff (%)", None, 100 * peer["field_flatness_own"], ".3f"),
        ("active length N lambda/2 (mm)", 1e3 * l_nlam,
         1e3 * peer["active_length_n_lambda_half_m"], ".3f"),
        ("active length 2N L_mid, cavsim2d's (mm)", None, 1e3 * l_own, ".3f"),
    ]
    width = max(len(r[0]) for r in rows) + 2
    print(f"  {'':{width}s}{'cavityrom':>16s}{'cavsim2d':>16s}{'rel. diff':>12s}")
    for name, ours, theirs, fmt in rows:
        a = "-" if ours is None else format(ours, fmt)
        b = "-" if theirs is None else format(theirs, fmt)
        print(f"  {name:{width}s}{a:>16s}{b:>16s}{_rel(ours, theirs):>12s}")
    pb = np.asarray(peer["passband_hz"][:n])
    print("  passband, cavsim2d / cavityrom - 1: "
          + " ".join(f"{d:+.1e}" for d in pb / result.passband_hz - 1))
    m = peer["mesh"]
    print(f"  mesh: cavityrom P2 H_phi, {result.mesh['elements']} triangle6 "
          f"({rf.mesh_size_mm:g} mm / wall {rf.wall_mesh_size_mm:g} mm), {result.mesh['dofs']} "
          f"unknowns; cavsim2d {peer['cavsim2d']} (NGSolve {peer['ngsolve']}) HCurl({m['p']}) x "
          f"H1({m['p'] + 1}), {m['elements']} triangles (h {m['h_mm']:g} mm, curved to order "
          f"{m['geometry_order']}), {m['dofs']} unknowns")
    ts = peer["timings_s"]
    one = sum(v for k, v in t_rf.items() if k != "solve_other_closure")
    print(f"  wall time: cavityrom rf analysis {one:.2f} s (mesh, assembly, solve, post; "
          f"{sum(t_rf.values()):.2f} s with the other closure's pi mode); cavsim2d run_eigenmode "
          f"{ts['run_eigenmode']:.2f} s (cpu {ts['run_eigenmode_cpu']:.2f}; mesh, solve, figures "
          f"of every mode, its files), whole peer process {ts['total']:.2f} s (imports "
          f"{ts['import']:.2f} s)")
    print("  conventions: both R/Q are V^2/(wU) with V over the whole axis (pipes included); "
          "cavityrom's Eacc over N lambda/2, cavsim2d's over 2N L_mid; G over the metal walls "
          "(cavsim2d's PEC set includes the electric end caps, where the field is ~1e-3 of the "
          "cells'); ends: cavityrom 'electric' = natural condition of H_phi = cavsim2d 'e' (cut "
          "tagged PEC), 'magnetic' = H_phi = 0 = cavsim2d 'm' (PMC, natural)")


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mesh", nargs="*", type=float, metavar="MM",
                        help="mesh_size_mm wall_mesh_size_mm (default: the config's)")
    parser.add_argument("--cavsim2d-python", default=None, metavar="PATH",
                        help="interpreter of the cavsim2d peer (default: "
                             "$CAVITYROM_CAVSIM2D_PYTHON; none: skipped)")
    parser.add_argument("--cavsim2d-mesh", default="20,3", metavar="H,P",
                        help="cavsim2d's mesh: largest element (mm), HCurl order (default 20,3)")
    args = parser.parse_args(argv)
    if len(args.mesh) not in (0, 2):
        parser.error("give both mesh_size_mm and wall_mesh_size_mm, or neither")
    h_text, p_text = args.cavsim2d_mesh.split(",")
    cfg = default_config()
    rf = cfg.rf
    if len(args.mesh) == 2:
        rf = dataclasses.replace(rf, mesh_size_mm=args.mesh[0], wall_mesh_size_mm=args.mesh[1])
    times = {}
    t0 = time.perf_counter()
    geom = build_geometry(cfg.geometry)
    times["geometry"] = time.perf_counter() - t0
    result = analyse_rf(geom, rf)
    times.update(result.timings_s)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        result.save(out)
        times["files"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_figures(result, out)
        times["figures"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_text(out / "summary.md", summary_markdown(result))
        times["summary"] = time.perf_counter() - t0
    total = sum(times.values())
    print(f"rf stage, TESLA {geom.cells}-cell: mesh {rf.mesh_size_mm:g} mm / wall "
          f"{rf.wall_mesh_size_mm:g} mm, {result.mesh['elements']} triangle6, "
          f"{result.mesh['dofs']} unknowns, {rf.end_closure} ends")
    for name, value in times.items():
        print(f"  {name:<22} {value:7.2f} s")
    print(f"  {'total':<22} {total:7.2f} s   (target <= 10 s)")
    print(f"pi mode {result.pi_mode_frequency_hz / 1e6:.6f} MHz, R/Q {result.r_over_q_ohm:.2f} Ohm, "
          f"G {result.geometry_factor_ohm:.2f} Ohm, Epk/Eacc {result.epk_over_eacc:.4f}, "
          f"Bpk/Eacc {result.bpk_over_eacc_mt_per_mv_m:.4f} mT/(MV/m), k_cc "
          f"{100 * result.cell_coupling:.3f} %, flatness {100 * result.field_flatness:.1f} %, "
          f"closure shift {result.closure_shift_hz:+.1f} Hz")
    python = cavsim2d_python(args.cavsim2d_python)
    if python is None:
        print("== cavsim2d peer: no interpreter (--cavsim2d-python PATH or "
              "$CAVITYROM_CAVSIM2D_PYTHON), skipped")
        return
    if not os.path.exists(python):
        print(f"== cavsim2d peer: {python} does not exist, skipped")
        return
    compare_cavsim2d(geom, rf, result, result.timings_s, python, float(h_text), int(p_text))


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main(sys.argv[1:])
