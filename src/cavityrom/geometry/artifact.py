"""The geometry stage's artifact, :class:`Cavity` (profile + mesh + mass), and :func:`build`.

Examples
--------
>>> from cavityrom.config import load_config
>>> cav = build(load_config(overrides=["geometry.cells=0", "mesh.size_mm=2.8"]))
>>> round(cav.geometry.total_length_mm, 1), cav.mesh.n_elements > 0
(240.0, True)
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._io import read_json, write_text
from .._progress import timed
from .cavity import CavityGeometry, build_geometry
from .mesh import CavityMesh, mesh_geometry, outer_offset_error

__all__ = ["Cavity", "build", "summary_markdown"]

logger = logging.getLogger(__name__)


@dataclass
class Cavity:
    """What the geometry stage hands on: the profile, its mesh, and the mass at the density.

    Attributes
    ----------
    geometry : CavityGeometry
    mesh : CavityMesh
    density_kg_m3 : float
        The density the masses refer to (``material.density_kg_m3``).
    mass_kg : float
        Mesh mass 2 pi rho ∫ r dA.
    contour_mass_kg : float
        Thin-wall surface-of-revolution mass of the contour (the check of the mesh mass).
    outer_offset_error : float or None
        Largest relative deviation of the outer wall nodes from the wall thickness.
    """

    geometry: CavityGeometry
    mesh: CavityMesh
    density_kg_m3: float
    mass_kg: float
    contour_mass_kg: float
    outer_offset_error: float | None

    def to_skfem(self):
        """``(skfem.MeshTri2, {boundary name: facet indices})``."""
        return self.mesh.to_skfem()

    # ------------------------------------------------------------------ files
    def save(self, folder: str | Path) -> list[Path]:
        """Write ``geometry.json``, ``mesh.msh``, ``mesh.vtu``, ``profile.png``, ``summary.md``."""
        from .plot import plot_profile

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        mesh = self.mesh
        with timed(logger, f"writing {folder}"):
            paths = [mesh.save(folder / "mesh.msh", folder / "mesh.vtu"), folder / "mesh.vtu"]
            paths.append(self.geometry.save(
                folder / "geometry.json", mass_kg=self.mass_kg,
                contour_mass_kg=self.contour_mass_kg, density_kg_m3=self.density_kg_m3,
                nodes=mesh.n_nodes, elements=mesh.n_elements, mesh_size_mm=mesh.size_mm,
                outer_offset_error=self.outer_offset_error,
                boundaries={k: int(v.shape[0]) for k, v in mesh.boundaries.items()}))
            paths.append(plot_profile(self.geometry, mesh, folder / "profile.png"))
            paths.append(write_text(folder / "summary.md", summary_markdown(self)))
        return paths

    @classmethod
    def load(cls, folder: str | Path) -> "Cavity":
        """Rebuild from the files of :meth:`save` (the profile from the config it stores)."""
        folder = Path(folder)
        data: dict[str, Any] = read_json(folder / "geometry.json")
        mesh = CavityMesh.load(folder / "mesh.msh")
        mesh.size_mm = float(data["mesh_size_mm"])  # a .msh file does not hold the target size
        return cls(geometry=CavityGeometry.load(folder / "geometry.json"), mesh=mesh,
                   density_kg_m3=float(data["density_kg_m3"]), mass_kg=float(data["mass_kg"]),
                   contour_mass_kg=float(data["contour_mass_kg"]),
                   outer_offset_error=data.get("outer_offset_error"))


def build(config: Any) -> Cavity:
    """Contour, wall and Gmsh mesh of the configured cavity (the geometry stage).

    Parameters
    ----------
    config : Config or ConfigPart
        Reads ``geometry``, ``mesh.size_mm`` and ``material.density_kg_m3`` (for the mass).

    Returns
    -------
    Cavity

    Raises
    ------
    InputError
        An infeasible geometry or mesh size, naming the key (before any meshing).
    """
    geom = build_geometry(config.geometry)
    mesh = mesh_geometry(geom, config.mesh.size_mm)
    rho = config.material.density_kg_m3
    cavity = Cavity(geometry=geom, mesh=mesh, density_kg_m3=rho, mass_kg=mesh.mass_kg(rho),
                    contour_mass_kg=geom.contour_mass_kg(rho),
                    outer_offset_error=outer_offset_error(geom, mesh))
    logger.info("geometry: active length %.3f mm, mass %.4f kg, %d nodes",
                geom.active_length_mm, cavity.mass_kg, mesh.n_nodes)
    return cavity


def summary_markdown(cavity: Cavity, heading: bool = True) -> str:
    """The stage summary (lengths, wall angles, mass, mesh) as Markdown, from the artifact.

    ``heading=False`` gives the body alone (no title, no figure link), for the run report.
    """
    geom, mesh = cavity.geometry, cavity.mesh
    a = geom.wall_angle_deg
    fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
    lines = (["# cavityrom geometry", ""] if heading else []) + [
        f"- cells: {geom.cells}; wall thickness {geom.wall_thickness_mm:g} mm; "
        f"stiffening rings: {len(geom.rings)}",
        f"- active length: {geom.active_length_mm:.3f} mm; total length (with beam pipes): "
        f"{geom.total_length_mm:.3f} mm",
        f"- wall angle from the axis-normal plane (deg): mid {fmt(a['mid'])}, end left "
        f"{fmt(a['end_left'])}, end right {fmt(a['end_right'])}",
        f"- mid-plane (support `mid-fixed`): z = {geom.mid_plane_z_m * 1e3:.3f} mm",
        f"- mass at {cavity.density_kg_m3:g} kg/m^3: mesh {cavity.mass_kg:.5f} kg (2 pi rho ∫ r dA), "
        f"thin-wall contour {cavity.contour_mass_kg:.5f} kg (difference "
        f"{100 * (cavity.mass_kg / cavity.contour_mass_kg - 1):+.2e} %)",
        f"- mesh: {mesh.n_nodes} nodes, {mesh.n_elements} second-order triangles, size "
        f"{mesh.size_mm:g} mm, {len(mesh.boundaries['mid'])} elements across the wall at the mid-plane",
    ]
    if cavity.outer_offset_error is not None:
        lines.append(f"- outer wall nodes: largest deviation of their distance to the inner contour "
                     f"from t: {100 * cavity.outer_offset_error:.2e} % of t")
    if heading:
        lines += ["", "![profile](profile.png)", ""]
    return "\n".join(lines)
