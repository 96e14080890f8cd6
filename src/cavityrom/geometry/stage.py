"""The geometry stage: contour, wall and mesh of the configured cavity (:func:`build`)."""

from __future__ import annotations

from pathlib import Path

from ..report import Figure, Section
from ..stage import Stage
from .artifact import Cavity, build, summary_markdown
from .cavity import build_geometry

__all__ = ["STAGE"]


def _report(cavity: Cavity, folder: Path) -> list[Section]:
    return [Section("Geometry and mesh", summary_markdown(cavity, heading=False),
                    [Figure(folder / "profile.png", "Profile, wall and mesh zooms")])]


def _check(config, options) -> None:
    build_geometry(config.geometry)  # feasibility of the profile and the wall, naming the key


def _estimate(config, options):
    from ..budget import estimate_work

    # a mesh is made to be solved: the memory of one harmonic on it must fit
    return estimate_work(config, extra=("mesh", "smallest analysis"), label="geometry")


def _given(path: Path, config, options) -> Cavity:
    """The cavity of ``config``'s geometry on a mesh file (``modes --mesh FILE``)."""
    from ..errors import InputError
    from .mesh import CavityMesh

    if not path.is_file():
        raise InputError(str(path), "is not a mesh file (mesh.msh of `cavityrom geometry`)")
    geom = build_geometry(config.geometry)
    mesh = CavityMesh.load(path)
    rho = config.material.density_kg_m3
    return Cavity(geometry=geom, mesh=mesh, density_kg_m3=rho, mass_kg=mesh.mass_kg(rho),
                  contour_mass_kg=geom.contour_mass_kg(rho), outer_offset_error=None)


STAGE = Stage(name="geometry", title="Geometry and mesh",
              reads=("geometry", "mesh", "material.density_kg_m3"), upstream=(),
              compute=lambda inputs, part, options: build(part),
              save=lambda cav, folder, options: cav.save(folder),
              load=lambda folder, inputs: Cavity.load(folder), report=_report, check=_check,
              estimate=_estimate, given=_given, command="geometry",
              help="build the cavity profile and its Gmsh mesh")
