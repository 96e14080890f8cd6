"""The stage functions behind ``cavityrom run``: compute or load each artifact, build the report.

Each stage has ``compute(folder, config, upstream) -> artifact`` (which writes the stage's files
into ``folder``) and ``load(folder, config, upstream) -> artifact`` (which rebuilds the artifact
from those files). ``upstream`` maps earlier stage names to their artifacts.
"""

from __future__ import annotations

import re
import time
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


# ---------------------------------------------------------------------------- modes
def _modes_compute(folder: Path, config: Config, upstream: dict):
    from .fem import compute_modes
    from .fem.command import write_outputs

    cmesh = upstream["geometry"].mesh
    mesh, facets = cmesh.to_skfem()
    m = config.modes
    t0 = time.perf_counter()
    result = compute_modes(mesh, facets, config.material, m.harmonics, m.supports, m.count,
                           config=config.to_dict())
    write_outputs(folder, config, result, cmesh,
                  timings={"assembly and eigen solves": time.perf_counter() - t0})
    return result


def _modes_load(folder: Path, config: Config, upstream: dict):
    from .fem import ModalResult

    return ModalResult.load(folder)


# ---------------------------------------------------------------------------- table2
def _table2_compute(folder: Path, config: Config, upstream: dict):
    from ._progress import progress
    from .compare import make_table2
    from .errors import InputError

    geo = upstream["geometry"]
    try:
        return make_table2(config, folder, result=upstream["modes"], geometry=geo.geometry,
                           cavity_mesh=geo.mesh)
    except InputError as exc:  # e.g. modes.count too small to reach the top of Table 2
        progress(f"table2: the modes stage's result does not serve ({exc}); solving its own")
        return make_table2(config, folder, geometry=geo.geometry, cavity_mesh=geo.mesh)


def _table2_load(folder: Path, config: Config, upstream: dict):
    from .compare import Table2Comparison

    return Table2Comparison.load(folder)


# ---------------------------------------------------------------------------- rom
@dataclass
class RomArtifacts:
    """Design ROM of every actuated support, and the full ROM (spillover model) of ``rom.bc``."""

    design: dict[str, Any]
    full: dict[str, Any]


def _full_rom_name(bc: str) -> str:
    return f"full_rom_{bc}.json"


def _rom_compute(folder: Path, config: Config, upstream: dict) -> RomArtifacts:
    from ._progress import step
    from .fem import assemble
    from .rom.command import build_and_write, rom_options, spillover_rom

    mesh, facets = upstream["geometry"].to_skfem()
    with step("assemble n = 0 for the ROMs"):
        system = assemble(mesh, facets, config.material, harmonic=0)
    design, full = {}, {}
    for bc in ACTUATED_SUPPORTS:
        opts = rom_options(config, bc)
        # the full FE response check (200 direct solves, 0.1 s each) for the controlled
        # support; a 30-point check for the others keeps `cavityrom run` within its time
        # budget (`cavityrom rom --bc NAME` checks any support at 200 frequencies)
        design[bc] = build_and_write(folder / bc, config, system, opts,
                                     check_frequencies=200 if bc == config.rom.bc else 30,
                                     mass_check_modes=60)
    bc = config.rom.bc
    with step(f"full ROM of {bc} up to {config.control.spillover_fmax_hz:g} Hz (spillover model)"):
        full[bc] = spillover_rom(system, config, bc)
    full[bc].save(folder / _full_rom_name(bc))
    return RomArtifacts(design, full)


def _rom_load(folder: Path, config: Config, upstream: dict) -> RomArtifacts:
    from .rom import ModalROM

    design = {bc: ModalROM.load(folder / bc / "rom.json") for bc in ACTUATED_SUPPORTS}
    bc = config.rom.bc
    return RomArtifacts(design, {bc: ModalROM.load(folder / _full_rom_name(bc))})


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
    "modes": (_modes_compute, _modes_load),
    "table2": (_table2_compute, _table2_load),
    "rom": (_rom_compute, _rom_load),
    "control": (_control_compute, _control_load),
}


_IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)]+\.png)\)")


def _section_from_summary(title: str, folder: Path, intro: str = "") -> Section:
    """A report section from a stage's ``summary.md``: its text, its figures embedded.

    Image links of the summary become report figures (caption = link text); PNG files of the
    folder that the summary does not link are added after them, so no figure is left out.
    """
    summary = folder / "summary.md"
    text = summary.read_text(encoding="utf-8") if summary.is_file() else ""
    figures: list[Figure] = []
    for caption, name in _IMAGE.findall(text):
        if (folder / name).is_file():
            figures.append(Figure(folder / name, caption or name))
    text = _IMAGE.sub("", text)
    captions = {f.caption.strip() for f in figures}
    text = "\n".join(line for line in text.splitlines() if line.strip() not in captions)
    text = re.sub(r"\n{3,}", "\n\n", text)
    # the stage summary's own top heading gives way to the report's section title
    text = re.sub(r"^# .*\n", "", text, count=1)
    text = re.sub(r"^(#+) ", lambda m: "#" * (len(m.group(1)) + 1) + " ", text, flags=re.M)
    linked = {f.path.name for f in figures}
    for png in sorted(folder.glob("*.png")):
        if png.name not in linked:
            figures.append(Figure(png, png.stem.replace("_", " ")))
    return Section(title, (intro + "\n\n" + text).strip(), figures)


ASSUMPTIONS = """\
- **Bare cavity**: the niobium shell alone, no helium vessel, no tuner, no end groups or flanges,
  no stiffening rings unless `geometry.stiffening_rings.enabled`; beam pipes are plain tubes of
  length `geometry.beam_pipe_length_mm` (the real end-group lengths are not public).
- **Material**: linear isotropic, E = {E:g} GPa, nu = {nu:g}, rho = {rho:g} kg/m^3 (the paper does
  not say which niobium constants its ANSYS model used).
- **Supports**: ideal clamps of the whole end face or of the mid-plane wall section; the real
  cavity hangs in a helium vessel whose stiffness lies somewhere between these idealisations.
- **Axisymmetric body**: the modes of every Fourier harmonic are exact 3-D modes of the
  axisymmetric body; anything non-axisymmetric (ports, couplers) is absent.
- **ROM**: longitudinal n = 0 modes only, modal damping zeta = {zeta:g} (mechanical Q = {q:g});
  actuator = tuner force on the end faces, sensor = mean axial displacement of the left end face.
- **Control**: velocity feedback u = -gamma b^T d(delta)/dt through an observer of the end
  displacement (the correct form of the paper's eqs. 46/52, which print delta).
"""


def build_report(config: Config, out: Path, artifacts: dict[str, Any], records: list) -> Report:
    """The run report: one section per stage (from its summary.md and figures) plus assumptions."""
    z = config.rom.damping_ratio
    timing = "\n".join(
        ["| stage | status | time (s) | folder |", "|---|---|---|---|"]
        + [f"| {r.name} | {'reused' if r.reused else 'computed'} | {r.elapsed_s:.1f} | "
           f"`{r.folder.relative_to(out).as_posix()}/` |" for r in records])
    sections = [
        _section_from_summary("Geometry and mesh", out / "geometry"),
        _section_from_summary("Mode spectra (Fourier-harmonic axisymmetric FE)", out / "modes"),
        _section_from_summary("Table 2 of the paper and the measured microphonic lines", out / "table2"),
    ]
    for bc in ACTUATED_SUPPORTS:
        sections.append(_section_from_summary(f"Reduced-order model, {bc}", out / "rom" / bc))
    sections.append(_section_from_summary(
        f"Controller, closed loop and spillover ({config.rom.bc})", out / "control"))
    sections.append(Section("Model assumptions", ASSUMPTIONS.format(
        E=config.material.youngs_modulus_gpa, nu=config.material.poisson_ratio,
        rho=config.material.density_kg_m3, zeta=z, q=(1 / (2 * z)) if z > 0 else float("inf"))))
    sections.append(Section("Stages and timings", timing))
    from . import __version__

    preamble = (f"cavityrom {__version__}: {config.geometry.cells}-cell cavity, wall "
                f"{config.geometry.wall_thickness_mm:g} mm, mesh {config.mesh.size_mm:g} mm, "
                f"config hash `{config.digest()}`. Every number below was computed by this run or, "
                "for stages marked reused under *Stages and timings*, by the earlier run with the "
                "same config whose files it reused; the stage folders hold the machine-readable "
                "files (JSON, CSV) behind it.")
    return Report("cavityrom report", sections, preamble)
