"""The stage functions behind ``cavityrom run``: compute or load each artifact, build the report.

Each stage has ``compute(folder, config, upstream) -> artifact`` (which writes the stage's files
into ``folder``) and ``load(folder, config, upstream) -> artifact`` (which rebuilds the artifact
from those files). ``upstream`` maps earlier stage names to their artifacts.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .config import ACTUATED_SUPPORTS, Config
from .report import Figure, Report, Section

__all__ = ["STAGE_FUNCTIONS", "check_inputs", "build_report", "GeometryArtifacts"]


@dataclass
class GeometryArtifacts:
    """What the geometry stage hands on: the profile and the mesh (with skfem view)."""

    geometry: Any
    mesh: Any

    def to_skfem(self):
        return self.mesh.to_skfem()


def check_inputs(config: Config) -> None:
    """Every input check that can fail, run before any work or any file (raises InputError)."""
    from .geometry import build_geometry

    build_geometry(config.geometry)


# ---------------------------------------------------------------------------- geometry
def _geometry_compute(folder: Path, config: Config, upstream: dict) -> GeometryArtifacts:
    from .geometry import build_geometry, mesh_geometry
    from .geometry.command import write_outputs

    geom = build_geometry(config.geometry)
    mesh = mesh_geometry(geom, config.mesh.size_mm)
    write_outputs(folder, config, geom, mesh)
    return GeometryArtifacts(geom, mesh)


def _geometry_load(folder: Path, config: Config, upstream: dict) -> GeometryArtifacts:
    from .geometry import CavityGeometry, CavityMesh

    return GeometryArtifacts(CavityGeometry.load(folder / "geometry.json"),
                             CavityMesh.load(folder / "mesh.msh"))


# ---------------------------------------------------------------------------- table2
def _table2_compute(folder: Path, config: Config, upstream: dict):
    from .compare import make_table2

    geo = upstream["geometry"]
    return make_table2(config, folder, result=upstream["modes"], geometry=geo.geometry,
                       cavity_mesh=geo.mesh, sensitivity=True)


def _table2_load(folder: Path, config: Config, upstream: dict):
    from .compare import Table2Comparison

    return Table2Comparison.load(folder)


# ---------------------------------------------------------------------------- control
def _control_compute(folder: Path, config: Config, upstream: dict):
    from .control import run_control_study

    roms = upstream["rom"]
    study = run_control_study(roms.design[config.rom.bc], config.control, roms.full[config.rom.bc])
    study.write(folder)
    return study.design


def _control_load(folder: Path, config: Config, upstream: dict):
    from .control import ControllerDesign

    return ControllerDesign.load(folder / "design.json")


STAGE_FUNCTIONS = {
    "geometry": (_geometry_compute, _geometry_load),
    "table2": (_table2_compute, _table2_load),
    "control": (_control_compute, _control_load),
}


_IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)]+\.png)\)")


def _section_from_summary(title: str, folder: Path, intro: str = "") -> Section:
    """A report section from a stage's ``summary.md``: its text, its figures embedded.

    Image links of the summary become report figures (caption = link text); PNG files of the
    folder that the summary does not link are added after them, so no figure is left out.
    """
    summary = folder / "summary.md"
    text = summary.read_text() if summary.is_file() else ""
    figures: list[Figure] = []
    for caption, name in _IMAGE.findall(text):
        if (folder / name).is_file():
            figures.append(Figure(folder / name, caption or name))
    text = _IMAGE.sub("", text)
    # the stage summary's own top heading is replaced by the report's section title
    text = re.sub(r"^# .*\n", "", text, count=1)
    text = re.sub(r"^(#+) ", lambda m: "#" * (len(m.group(1)) + 1) + " ", text, flags=re.M)
    linked = {f.path.name for f in figures}
    for png in sorted(folder.glob("*.png")):
        if png.name not in linked:
            figures.append(Figure(png, png.stem.replace("_", " ")))
    return Section(title, (intro + "\n\n" + text).strip(), figures)
