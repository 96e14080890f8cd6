"""``cavityrom geometry``: the cavity profile, its wall and the Gmsh mesh.

Writes into ``--out``: ``geometry.json`` (active and total length, mass, wall angles, node and
element counts, the geometry config), ``mesh.msh`` (Gmsh 2.2, named boundaries), ``mesh.vtu``,
``profile.png`` and ``summary.md``. Everything is validated before ``--out`` is created.

Examples
--------
``cavityrom geometry --out out/geometry --set geometry.cells=0``
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .._io import write_text
from .._progress import progress, step
from ..config import Config
from ..errors import InputError
from .cavity import CavityGeometry, build_geometry
from .mesh import CavityMesh, mesh_geometry, outer_offset_error
from .plot import plot_profile

__all__ = ["add_arguments", "run", "write_outputs"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options beyond the common ones: the mesh size is ``--set mesh.size_mm=...``."""
    parser.epilog = "mesh size: --set mesh.size_mm=1.4; plain tube: --set geometry.cells=0"


def _summary(geom: CavityGeometry, mesh: CavityMesh, mass_mesh: float, mass_contour: float,
             offset_err: float | None, density: float) -> str:
    a = geom.wall_angle_deg
    fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
    lines = [
        "# cavityrom geometry",
        "",
        f"- cells: {geom.cells}; wall thickness {geom.wall_thickness_mm:g} mm; "
        f"stiffening rings: {len(geom.rings)}",
        f"- active length: {geom.active_length_mm:.3f} mm; total length (with beam pipes): "
        f"{geom.total_length_mm:.3f} mm",
        f"- wall angle from the axis-normal plane (deg): mid {fmt(a['mid'])}, end left "
        f"{fmt(a['end_left'])}, end right {fmt(a['end_right'])}",
        f"- mid-plane (support `mid-fixed`): z = {geom.mid_plane_z_m * 1e3:.3f} mm",
        f"- mass at {density:g} kg/m^3: mesh {mass_mesh:.5f} kg (2 pi rho ∫ r dA), thin-wall contour "
        f"{mass_contour:.5f} kg (difference {100 * (mass_mesh / mass_contour - 1):+.2e} %)",
        f"- mesh: {mesh.n_nodes} nodes, {mesh.n_elements} second-order triangles, size "
        f"{mesh.size_mm:g} mm, {len(mesh.boundaries['mid'])} elements across the wall at the mid-plane",
    ]
    if offset_err is not None:
        lines.append(f"- outer wall nodes: largest deviation of their distance to the inner contour "
                     f"from t: {100 * offset_err:.2e} % of t")
    lines += ["", "![profile](profile.png)", ""]
    return "\n".join(lines)


def write_outputs(out: Path, config: Config, geom: CavityGeometry, mesh: CavityMesh) -> None:
    """Write geometry.json, mesh.msh, mesh.vtu, profile.png and summary.md into ``out``."""
    rho = config.material.density_kg_m3
    mass_mesh = mesh.mass_kg(rho)
    mass_contour = geom.contour_mass_kg(rho)
    offset_err = outer_offset_error(geom, mesh)
    out.mkdir(parents=True, exist_ok=True)
    with step(f"writing {out}"):
        mesh.save(out / "mesh.msh", out / "mesh.vtu")
        geom.save(
            out / "geometry.json",
            mass_kg=mass_mesh,
            contour_mass_kg=mass_contour,
            density_kg_m3=rho,
            nodes=mesh.n_nodes,
            elements=mesh.n_elements,
            mesh_size_mm=mesh.size_mm,
            outer_offset_error=offset_err,
            boundaries={k: int(v.shape[0]) for k, v in mesh.boundaries.items()},
        )
        plot_profile(geom, mesh, out / "profile.png")
        write_text(out / "summary.md", _summary(geom, mesh, mass_mesh, mass_contour, offset_err, rho))
    progress(f"geometry: active length {geom.active_length_mm:.3f} mm, mass {mass_mesh:.4f} kg, "
             f"{mesh.n_nodes} nodes -> {out}")


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """Build, mesh and export the cavity of ``config`` into ``out``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", f"{out} exists and is not a folder")
    # validation first, silently: a bad input gives one line on stderr and nothing else
    geom = build_geometry(config.geometry)
    mesh = mesh_geometry(geom, config.mesh.size_mm)  # validates mesh.size_mm before any message
    write_outputs(out, config, geom, mesh)
