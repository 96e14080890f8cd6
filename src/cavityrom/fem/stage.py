"""The fem (``modes``) stage: :func:`solve` a cavity's modes, their files and report section.

Examples
--------
>>> from cavityrom.config import load_config
>>> from cavityrom.geometry import build
>>> cfg = load_config(overrides=["geometry.cells=0", "mesh.size_mm=2.8", "modes.harmonics=[0]",
...                              "modes.count=2", 'modes.supports=["fixed-free"]'])
>>> modes = solve(build(cfg), cfg)
>>> [m.family for m in modes.modes]
['torsional', 'longitudinal']
>>> modes.system(0).harmonic, sorted(modes.config)
(0, ['fe_mesh', 'geometry', 'material', 'mesh', 'modes', 'supports'])
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._io import write_text
from .._progress import timed
from ..errors import InputError
from ..report import Figure, Section
from ..stage import Option, Output, Stage, section_dict
from .classify import FAMILIES
from .modal import compute_modes
from .result import ModalResult
from .springs import model_spring
from .supports import SUPPORTS

__all__ = ["solve", "operators", "provenance", "load_modes", "save_outputs", "summary_markdown",
           "figure_captions", "STAGE"]

logger = logging.getLogger(__name__)


def provenance(cavity: Any, config: Any) -> dict[str, Any]:
    """The config sections behind a modal result of ``cavity``: geometry, mesh, material, modes,
    supports (the end spring: :attr:`ModalResult.end_spring_n_per_m`)."""
    out = {"geometry": section_dict(cavity.geometry.config),
           "mesh": {"size_mm": cavity.mesh.size_mm},
           "material": section_dict(config.material), "modes": section_dict(config.modes),
           "supports": section_dict(config.supports)}
    return out


def operators(cavity: Any, config: Any) -> ModalResult:
    """A modal result with no modes yet: the operators of ``cavity`` (assembled on first use by
    :meth:`ModalResult.system`), to solve modes on demand (:meth:`ModalResult.solve`)."""
    return ModalResult(modes=[], config=provenance(cavity, config), cavity=cavity)


def load_modes(folder: str | Path, result: ModalResult | None = None) -> ModalResult:
    """A modal result saved by :func:`save_outputs`, with its cavity (``mesh.msh`` and the recorded
    geometry) attached, so that later stages can solve further modes on it (``result``: the
    result of ``folder``, already read)."""
    from ..config import GeometryConfig, build_section
    from ..geometry import Cavity, CavityMesh, build_geometry

    folder = Path(folder)
    result = ModalResult.load(folder) if result is None else result
    if "geometry" not in result.config or "material" not in result.config:
        raise InputError(str(folder / "modes.json"), "does not record its geometry and material; "
                                                     "recompute it with this version")
    geom = build_geometry(build_section(GeometryConfig, result.config["geometry"], "geometry"))
    mesh = CavityMesh.load(folder / "mesh.msh")
    mesh.size_mm = float(result.config["mesh"]["size_mm"])
    rho = result.material.density_kg_m3
    result.cavity = Cavity(geometry=geom, mesh=mesh, density_kg_m3=rho, mass_kg=mesh.mass_kg(rho),
                           contour_mass_kg=geom.contour_mass_kg(rho), outer_offset_error=None)
    return result


def solve(cavity: Any, config: Any, workers: int | None = None) -> ModalResult:
    """Modes of every support and harmonic of ``config.modes`` on the cavity's mesh.

    Parameters
    ----------
    cavity : Cavity
        From :func:`cavityrom.geometry.build`.
    config : Config or ConfigPart
        Reads ``material`` and ``modes`` (harmonics, count, supports).
    workers : int, optional
        Threads of the (harmonic, support) solves (:func:`cavityrom.fem.compute_modes`).

    Returns
    -------
    ModalResult
        With the assembled systems kept (:meth:`ModalResult.system`) and provenance
        ``config`` = the geometry, mesh, material and modes sections behind it.
    """
    m = config.modes
    mesh, facets = cavity.to_skfem()
    t0 = time.perf_counter()
    result = compute_modes(mesh, facets, config.material, m.harmonics, m.supports, m.count,
                           config=provenance(cavity, config),
                           end_mass_kg=tuple(cavity.geometry.config.end_mass_kg), workers=workers,
                           end_spring_n_per_m=model_spring(config))
    result.timings["assembly and eigen solves"] = time.perf_counter() - t0
    result.cavity = cavity
    return result


def figure_captions(result: ModalResult) -> list[tuple[str, str]]:
    """(caption, file name) of every figure :func:`save_outputs` writes for ``result``."""
    out = [("Natural frequencies per support and family (marker: harmonic n)", "frequencies.png")]
    out += [(f"First mode of each family, {bc}: deformed r-z section", f"shapes_{bc}.png")
            for bc in result.supports]
    if result.select(harmonic=1, family="bending"):
        out.append(("First bending mode (n = 1) of each support, 3-D view", "bending_3d.png"))
    return out


def summary_markdown(result: ModalResult, heading: bool = True) -> str:
    """Mesh, timings and the lowest modes per support and family, as Markdown."""
    mesh_info = result.config.get("fe_mesh", {})
    lines = (["# cavityrom modes", ""] if heading else []) + [
        f"Mesh: {mesh_info.get('triangles')} P2 triangles, "
        f"{mesh_info.get('unknowns_per_harmonic')} unknowns per harmonic; material "
        + ", ".join(f"{k} = {v:g}" for k, v in result.config.get("material", {}).items()) + ".",
        *([] if result.end_spring_n_per_m is None else [
            "", f"Elastic end support: an axial spring of {result.end_spring_n_per_m:g} N/m "
            "between the end face and ground replaces the axial clamp of the right end (fixed-free) "
            "and of the left end (fixed-fixed) at n = 0; the face's U_r, U_theta stay clamped."]),
        "", "| step | time (s) |", "|---|---|"]
    lines += [f"| {k} | {v:.2f} |" for k, v in result.timings.items()]
    lines += ["", "Lowest elastic modes (n >= 1 modes are pairs in 3-D; m_eff = effective axial "
              "mass of n = 0 modes):", "",
              "| support | family | n | f (Hz) | energy share r/z/θ | m_eff (kg) |",
              "|---|---|---|---|---|---|"]
    for bc in result.supports:
        for fam in FAMILIES[1:]:  # the elastic families
            for m in sorted(result.select(bc=bc, family=fam), key=lambda m: m.frequency_hz)[:3]:
                s = m.energy_share
                meff = "" if m.effective_axial_mass_kg is None else f"{m.effective_axial_mass_kg:.3f}"
                lines.append(f"| {bc} | {fam} | {m.harmonic} | {m.frequency_hz:.3f} | "
                             f"{s['r']:.2f}/{s['z']:.2f}/{s['theta']:.2f} | {meff} |")
    lines += ["", "Files: modes.json, modes.csv, modes.npz, mesh.msh, modes.vtu, figures (PNG).", ""]
    return "\n".join(lines)


def save_outputs(result: ModalResult, folder: str | Path, figures: bool = True) -> list[Path]:
    """Write every file of the modes stage: JSON/CSV/NPZ, the mesh, VTU, figures, summary.

    ``result.cavity`` (the mesh the shapes live on) must be attached.
    """
    from ..executor import current
    from . import figures as figs
    from .export import write_vtu
    from .system import harmonic_basis

    folder = Path(folder)
    t = time.perf_counter()
    mesh, facets = result.cavity.to_skfem()
    basis = harmonic_basis(mesh)  # the same dof layout for every harmonic
    captions = figure_captions(result) if figures else []

    def files() -> list[Path]:
        return [*result.save(folder), result.cavity.mesh.save(folder / "mesh.msh"),
                write_vtu(folder / "modes.vtu", result, basis)]

    def draw(names: list[str]):
        def job() -> list[Path]:
            drawn = []
            for name in names:
                if name == "frequencies.png":
                    drawn.append(figs.frequency_chart(result, folder / name))
                elif name == "bending_3d.png":
                    drawn.append(figs.bending_3d(result, basis, facets, folder / name))
                else:
                    bc = name[len("shapes_"):-len(".png")]
                    drawn.append(figs.section_shapes(result, basis, bc, folder / name))
            return drawn
        return job

    paths: list[Path] = []
    if figures:
        # two processes of about equal work (measured: files 1.0 s, 3-D view 1.5 s and chart
        # 0.4 s, against 0.6 s for each support's section shapes)
        names = [name for _, name in captions]
        first = [n for n in names if n in ("bending_3d.png", "frequencies.png")]
        jobs = [lambda: files() + draw(first)(), draw([n for n in names if n not in first])]
        with timed(logger, "files and figures"):
            for part in current().map(jobs, "modes files and figures", local=True):
                paths += part
    else:
        paths += files()
    result.timings["files and figures"] = time.perf_counter() - t
    text = summary_markdown(result)
    text += "".join(f"\n{caption}\n\n![{caption}]({name})\n" for caption, name in captions)
    paths.append(write_text(folder / "summary.md", text))
    logger.info("modes written to %s", folder)
    return paths


# ---------------------------------------------------------------------------- the stage
def _compute(inputs, part, options) -> ModalResult:
    if not options.get("solve", True):   # the operators alone: later stages solve what they need
        return operators(inputs["geometry"], part)
    return solve(inputs["geometry"], part)


def _load(folder: Path, inputs: Mapping[str, Any]) -> ModalResult:
    result = ModalResult.load(folder)
    result.cavity = inputs["geometry"]
    return result


def _report(result: ModalResult, folder: Path) -> list[Section]:
    return [Section("Mode spectra (Fourier-harmonic axisymmetric FE)",
                    summary_markdown(result, heading=False),
                    [Figure(folder / name, caption) for caption, name in figure_captions(result)])]


def _parse_harmonics(text: Any, flag: str) -> tuple[int, ...]:
    """``--harmonics 0,1`` as a tuple of integers, repeats dropped (the ``modes.harmonics``
    declaration checks their range and count)."""
    if not isinstance(text, str):
        return tuple(text)
    try:
        values = tuple(int(v) for v in text.replace(" ", "").split(",") if v != "")
    except ValueError:
        raise InputError(flag, f"must be comma-separated integers >= 0, got {text!r}") from None
    return tuple(dict.fromkeys(values))


def _parse_count(text: Any, flag: str) -> int:
    """``--count K`` as an integer (the ``modes.count`` declaration checks its range)."""
    try:
        return int(text)
    except ValueError:
        raise InputError(flag, f"must be an integer > 0, got {text!r}") from None


def _supports(values: Any, flag: str) -> tuple[str, ...]:
    from .supports import check_support

    for bc in values:
        check_support(bc, flag)
    return tuple(dict.fromkeys(values))


@functools.lru_cache(maxsize=4)
def _mesh_file(path: str, mtime_ns: int):
    from ..geometry import CavityMesh

    return CavityMesh.load(path)


def _given_mesh(options):
    path = options.get("mesh")
    if path is None:
        return None
    return _mesh_file(str(path), Path(path).stat().st_mtime_ns)


def _check(config, options) -> None:
    from ..geometry.budget import check_harmonics, check_mesh_harmonics, check_mode_count

    mesh = _given_mesh(options)
    if mesh is not None:
        check_mesh_harmonics(config.modes.harmonics, mesh.nodes, mesh.triangles,
                             str(options["mesh"]))
        check_mode_count(config, unknowns=3 * mesh.n_nodes)
    else:
        check_harmonics(config.modes.harmonics, config.geometry, config.mesh.size_mm)
        check_mode_count(config)


def _estimate(config, options):
    from ..geometry.budget import estimate_work

    mesh = _given_mesh(options)
    return estimate_work(config, harmonics=None, unknowns=None if mesh is None else 3 * mesh.n_nodes,
                         label="modes")


def _given(path: Path, config, options) -> ModalResult:
    """A modes stage folder a user names (``--modes DIR``): read, checked, of the config's model
    (:func:`cavityrom.fem.checks.check_modes_folder`), with its cavity attached."""
    from .checks import check_modes_folder

    return load_modes(path, check_modes_folder(path, config, "--modes"))


OPTIONS = (
    Option("bc", f"support, repeatable (default: modes.supports; one of {', '.join(SUPPORTS)})",
           metavar="NAME", key="modes.supports", repeat=True, check=_supports),
    Option("harmonics", "Fourier harmonics, e.g. 0,1 (default: modes.harmonics)",
           metavar="N,N,...", key="modes.harmonics", check=_parse_harmonics),
    Option("count", "elastic modes per harmonic and support (default: modes.count)",
           metavar="K", key="modes.count", check=_parse_count),
    Option("mesh", "reuse a mesh.msh from `cavityrom geometry` instead of meshing",
           metavar="FILE", given="geometry"),
    Option("figures", "skip the PNG figures", type=bool, default=True, flag="--no-figures"),
    Option("solve", "solve the modes (False: the operators alone, for a study whose outputs "
           "solve what they need)", type=bool, default=True, cli=False),
)

#: harmonic -> the families whose lowest frequency the ``lowest`` output reports
LOWEST_FAMILIES = {0: ("longitudinal", "torsional"), 1: ("bending",)}


def _lowest_output(artifacts, config) -> dict:
    modes = artifacts["modes"]
    row: dict = {}
    for bc in config.modes.supports:
        for n in config.modes.harmonics:
            for fam in LOWEST_FAMILIES.get(n, ()):
                f = [m.frequency_hz for m in modes.select(bc=bc, harmonic=n, family=fam)]
                row[f"f_{fam}_{bc}_hz"] = float(min(f)) if f else None
    return row


OUTPUTS = (Output("lowest", {"modes": {}}, _lowest_output,
                  "lowest frequency per support and family: longitudinal, torsional (n = 0), "
                  "bending (n = 1)"),)


STAGE = Stage(name="modes", title="Mode spectra", reads=("material", "modes", "supports"),
              upstream=("geometry",), compute=_compute,
              save=lambda result, folder, options: save_outputs(result, folder,
                                                                figures=options.get("figures", True)),
              load=_load, report=_report, check=_check, estimate=_estimate, options=OPTIONS,
              given=_given, command="modes", help="Fourier-harmonic axisymmetric modal analysis",
              outputs=OUTPUTS)
