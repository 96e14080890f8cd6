"""Benchmark: Gmsh meshing of the default TESLA nine-cell wall at a few element sizes.

Prints, per size: time to build the geometry (tangents, offset checks), time to mesh (OCC model,
generate, read back), node and triangle6 counts, elements through the wall at the mid-plane, the
offset error of the outer nodes and the mesh-vs-contour mass difference.

    python bench/bench_mesh.py [size_mm ...]        (default sizes: 2.8 1.4 1.0 0.7)
"""

from __future__ import annotations

import sys
import time

from cavityrom.config import default_config
from cavityrom.geometry import build_geometry, mesh_geometry
from cavityrom.geometry.mesh import outer_offset_error


def main(sizes: list[float]) -> None:
    cfg = default_config()
    t0 = time.perf_counter()
    geom = build_geometry(cfg.geometry)
    t_geom = time.perf_counter() - t0
    rho = cfg.material.density_kg_m3
    m_contour = geom.contour_mass_kg(rho)
    print(f"TESLA {geom.cells}-cell, t = {geom.wall_thickness_mm} mm: build_geometry {t_geom:.3f} s, "
          f"thin-wall contour mass {m_contour:.5f} kg")
    print(f"{'size_mm':>8} {'mesh_s':>7} {'nodes':>8} {'tri6':>8} {'through_t':>9} "
          f"{'offset_err_%t':>13} {'mass_diff':>10}")
    for size in sizes:
        t0 = time.perf_counter()
        mesh = mesh_geometry(geom, size)
        t_mesh = time.perf_counter() - t0
        err = outer_offset_error(geom, mesh)
        dm = mesh.mass_kg(rho) / m_contour - 1
        print(f"{size:8.2f} {t_mesh:7.2f} {mesh.n_nodes:8d} {mesh.n_elements:8d} "
              f"{len(mesh.boundaries['mid']):9d} {100 * err:13.2e} {dm:10.2e}")


if __name__ == "__main__":
    from _record import recorded

    with recorded(__file__):
        main([float(s) for s in sys.argv[1:]] or [2.8, 1.4, 1.0, 0.7])
