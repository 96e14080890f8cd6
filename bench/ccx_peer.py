"""CalculiX peer for the n = 0 modes: CAX8 axisymmetric quads on the same cavity mesh.

CalculiX's CAX elements are axisymmetric without twist, i.e. our harmonic n = 0 r-z problem
(longitudinal and radial modes; no torsion). The geometry stage meshes 6-node triangles;
CalculiX 2.20 rejects many of them as CAX6 ("nonpositive jacobian" in the C3D15 expansion,
either orientation), so every triangle6 is split into three 8-node quads (corner, mid-edge,
centroid, mid-edge) placed with the triangle's own quadratic map: the same geometry, curved
edges included, and a CAX8 mesh three times finer than ours. Needs ``ccx`` on PATH
(``apt-get install calculix-ccx``); used by ``bench_modes.py`` only, never by the tests.

Usage: ``python bench/ccx_peer.py [size_mm]`` prints the comparison for the fixed supports.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cavityrom.fem.supports import CLAMPED_BOUNDARIES
from cavityrom.geometry.mesh import triangle6_shape_functions

CCX = shutil.which("ccx")

#: the clamped supports (free-free needs a shift CalculiX does not take)
CCX_SUPPORTS = ("fixed-free", "mid-fixed", "fixed-fixed")


def _p2_map(xy6: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Quadratic triangle map: (M, 6, 2) node coordinates at reference points (P, 2) -> (M, P, 2)."""
    N, _, _ = triangle6_shape_functions(ref[:, 0], ref[:, 1])  # (6, P), gmsh order
    return np.einsum("kp,mkd->mpd", N, xy6)


def quad8_mesh(cmesh) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Split every triangle6 into three CCW quad8 elements; returns nodes, quads, clamp nodes.

    ``clamp[name]`` are the quad nodes on the named boundary lines (found as the images of
    the boundary's triangle edges at the reference points 0, 1/4, 1/2, 3/4, 1).
    """
    v0, v1, v2 = (0.0, 0.0), (1.0, 0.0), (0.0, 1.0)
    m01, m12, m20, g = (0.5, 0.0), (0.5, 0.5), (0.0, 0.5), (1 / 3, 1 / 3)
    quads = [(v0, m01, g, m20), (v1, m12, g, m01), (v2, m20, g, m12)]
    ref = []
    for q in quads:
        corners = np.array(q)
        mids = 0.5 * (corners + np.roll(corners, -1, axis=0))
        ref.append(np.vstack([corners, mids]))               # quad8: 4 corners, 4 mid-sides
    ref = np.vstack(ref)                                     # (24, 2)
    xy = _p2_map(cmesh.nodes[cmesh.triangles], ref).reshape(-1, 2)
    scale = 1e-10 * np.abs(cmesh.nodes).max()
    key = np.round(xy / scale).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    nodes = xy[first]
    elements = inverse.ravel().reshape(-1, 8)
    boundary = {}
    lookup = {tuple(row): i for i, row in enumerate(np.round(nodes / scale).astype(np.int64))}
    for name, lines in cmesh.boundaries.items():
        a, b, m = (cmesh.nodes[lines[:, i]] for i in range(3))
        pts = []
        for t in (0.0, 0.25, 0.5, 0.75, 1.0):                # the line3 quadratic map
            pts.append((1 - t) * (1 - 2 * t) * a + t * (2 * t - 1) * b + 4 * t * (1 - t) * m)
        k = np.round(np.vstack(pts) / scale).astype(np.int64)
        boundary[name] = np.array(sorted({lookup[tuple(row)] for row in k if tuple(row) in lookup}))
    return nodes, elements, boundary


def write_deck(path: Path, cmesh, material, bc: str, count: int) -> int:
    """CalculiX input deck: nodes (x = r, y = z), CAX8 elements, clamp, *FREQUENCY.

    Returns the number of nodes."""
    nodes, quads, boundary = quad8_mesh(cmesh)
    lines = ["*HEADING", f"cavityrom peer check, {bc}, n = 0", "*NODE"]
    # CalculiX reads at most 20 characters per number: 13 significant digits fit
    lines += [f"{i + 1}, {r:.13g}, {z:.13g}" for i, (r, z) in enumerate(nodes)]
    lines.append("*ELEMENT, TYPE=CAX8, ELSET=EALL")
    lines += [f"{e + 1}, " + ", ".join(str(int(n) + 1) for n in q) for e, q in enumerate(quads)]
    clamped = np.unique(np.concatenate([boundary[name] for name in CLAMPED_BOUNDARIES[bc]]))
    lines.append("*NSET, NSET=FIX")
    lines += [", ".join(str(int(n) + 1) for n in clamped[i:i + 12]) for i in range(0, clamped.size, 12)]
    lines += ["*BOUNDARY", "FIX, 1, 2",
              "*MATERIAL, NAME=NB", "*ELASTIC",
              f"{material.youngs_modulus_pa:.10g}, {material.poisson_ratio}",
              "*DENSITY", f"{material.density_kg_m3}",
              "*SOLID SECTION, ELSET=EALL, MATERIAL=NB",
              "*STEP", "*FREQUENCY", f"{count}", "*END STEP", ""]
    path.write_text("\n".join(lines))
    return len(nodes)


def parse_frequencies(dat: Path) -> np.ndarray:
    """Frequencies (cycles/time) from the EIGENVALUE OUTPUT table of a .dat file."""
    text = dat.read_text()
    block = text.split("E I G E N V A L U E   O U T P U T", 1)[1]
    freqs = []
    for line in block.splitlines():
        parts = line.split()
        if len(parts) >= 4 and re.fullmatch(r"\d+", parts[0]):
            try:
                freqs.append(float(parts[3]))
            except ValueError:
                continue
        elif freqs and not line.strip():
            break
    return np.array(freqs)


def run_ccx(cmesh, material, bc: str, count: int) -> tuple[np.ndarray, float]:
    """Solve with CalculiX; returns (frequencies_hz, wall seconds of the ccx run)."""
    if CCX is None:
        raise FileNotFoundError("ccx not on PATH (apt-get install calculix-ccx)")
    with tempfile.TemporaryDirectory(prefix="cavityrom-ccx-") as tmp:
        deck = Path(tmp) / "job.inp"
        write_deck(deck, cmesh, material, bc, count)
        env = dict(os.environ, OMP_NUM_THREADS="1", CCX_NPROC_EQUATION_SOLVER="1")
        t = time.perf_counter()
        proc = subprocess.run([CCX, "job"], cwd=tmp, env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - t
        if proc.returncode != 0 or not (Path(tmp) / "job.dat").is_file():
            raise RuntimeError(f"ccx failed: {proc.stdout[-2000:]}{proc.stderr[-2000:]}")
        return parse_frequencies(Path(tmp) / "job.dat"), seconds


def compare(cmesh, material, count: int = 12, supports: tuple[str, ...] = CCX_SUPPORTS) -> list[dict]:
    """cavityrom n = 0 r-z modes vs CalculiX CAX8 on the same mesh, per clamped support."""
    from cavityrom.fem import assemble, modes_of

    mesh, facets = cmesh.to_skfem()
    t = time.perf_counter()
    system = assemble(mesh, facets, material, 0)
    t_asm = time.perf_counter() - t
    rows = []
    for bc in supports:
        f_ccx, t_ccx = run_ccx(cmesh, material, bc, count)
        t = time.perf_counter()
        # torsion is not in CAX: ask enough n = 0 modes to hold `count` r-z modes
        want = count
        while True:
            modes, _ = modes_of(system, bc, want + 6)
            rz = [m.frequency_hz for m in modes if m.family not in ("torsional", "rigid")]
            if len(rz) >= count:
                break
            want += 6
        t_ours = time.perf_counter() - t
        f_ours = np.array(rz[:count])
        k = min(len(f_ccx), count)
        rows.append({"bc": bc, "cavityrom_hz": f_ours[:k], "ccx_hz": f_ccx[:k],
                     "max_rel_diff": float(np.max(np.abs(f_ours[:k] / f_ccx[:k] - 1))),
                     "cavityrom_s": t_ours + t_asm / len(supports), "ccx_s": t_ccx})
    return rows


if __name__ == "__main__":  # pragma: no cover
    from cavityrom.config import default_config
    from cavityrom.geometry import build_geometry, mesh_geometry

    cfg = default_config()
    size = float(sys.argv[1]) if len(sys.argv) > 1 else cfg.mesh.size_mm
    cmesh = mesh_geometry(build_geometry(cfg.geometry), size)
    for row in compare(cmesh, cfg.material):
        print(f"{row['bc']:12s} max |Δf|/f = {row['max_rel_diff']:.2e}   "
              f"cavityrom {row['cavityrom_s']:.2f} s   ccx {row['ccx_s']:.2f} s")
        for a, b in zip(row["cavityrom_hz"], row["ccx_hz"]):
            print(f"    {a:12.4f} {b:12.4f}  {a / b - 1:+.2e}")
