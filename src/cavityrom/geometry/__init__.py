"""Geometry stage: parametric elliptical cavity -> wall of thickness t -> Gmsh second-order mesh.

Public API
----------
build_geometry(cfg) -> CavityGeometry      validated profile (raises InputError)
mesh_geometry(geom, size_mm) -> CavityMesh  Gmsh OCC, triangle6, named boundaries
CavityMesh.to_skfem() -> (skfem.MeshTri2, {name: facet indices})
CavityMesh.save(msh, vtu) / CavityMesh.load(msh)   boundary names kept
plot_profile(geom, mesh, png)               profile + mesh zooms

Examples
--------
>>> from cavityrom.config import default_config
>>> cfg = default_config()
>>> geom = build_geometry(cfg.geometry)
>>> round(geom.mid_plane_z_m, 6), round(geom.contour_mass_kg(cfg.material.density_kg_m3), 3)
(0.637316, 21.762)
"""

from .artifact import Cavity, build
from .cavity import HALF_CELL_SECTIONS, SCHEMA, CavityGeometry, Ring, build_geometry
from .contour import EllipseArc, Line, contour_distance
from .halfcell import HalfCell, solve_half_cell
from .mesh import BOUNDARY_NAMES, CavityMesh, mesh_geometry, outer_offset_error
from .plot import plot_profile

__all__ = [
    "build", "Cavity",
    "build_geometry",
    "mesh_geometry",
    "CavityGeometry",
    "CavityMesh",
    "Ring",
    "HalfCell",
    "solve_half_cell",
    "Line",
    "EllipseArc",
    "contour_distance",
    "outer_offset_error",
    "plot_profile",
    "BOUNDARY_NAMES",
    "SCHEMA",
    "HALF_CELL_SECTIONS",
]
