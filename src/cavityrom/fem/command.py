"""``cavityrom modes``: Fourier-harmonic axisymmetric modal analysis of the configured cavity.

Builds the geometry and its Gmsh mesh (or reads ``--mesh FILE``, a ``mesh.msh`` written by
``cavityrom geometry``), assembles K and M once per harmonic, solves every support, and writes
into ``--out``:

- ``modes.json`` (schema ``cavityrom.modes/1``), ``modes.csv``, ``modes.npz`` (shapes),
  ``mesh.msh`` (the mesh the shapes live on), ``modes.vtu`` (shapes for ParaView);
- ``frequencies.png`` (chart per support and family), ``shapes_<bc>.png`` (deformed r-z
  sections of the first mode of each family), ``bending_3d.png`` (3-D view, n = 1);
- ``summary.md``.

Examples
--------
``cavityrom modes --bc fixed-free --bc mid-fixed --harmonics 0,1 --count 6 --out out/modes``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .._io import write_text
from .._progress import progress, step
from ..config import Config, ModesConfig
from ..errors import InputError
from .classify import FAMILIES
from .supports import SUPPORTS, check_support

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry import CavityMesh
    from .result import ModalResult

__all__ = ["add_arguments", "run", "write_outputs", "modes_config_from_args", "summary_markdown"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom modes`` (the common ones come from :mod:`cavityrom.cli`)."""
    parser.add_argument("--bc", action="append", default=None, metavar="NAME",
                        help=f"support, repeatable (default: modes.supports; one of "
                             f"{', '.join(SUPPORTS)})")
    parser.add_argument("--harmonics", default=None, metavar="N,N,...",
                        help="Fourier harmonics, e.g. 0,1 (default: modes.harmonics)")
    parser.add_argument("--count", type=str, default=None, metavar="K",
                        help="elastic modes per harmonic and support (default: modes.count)")
    parser.add_argument("--mesh", default=None, metavar="FILE",
                        help="reuse a mesh.msh from `cavityrom geometry` instead of meshing")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def _parse_harmonics(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.replace(" ", "").split(",") if v != "")
    except ValueError:
        raise InputError("--harmonics", f"must be comma-separated integers >= 0, got {text!r}") from None
    if not values:
        raise InputError("--harmonics", "must list at least one harmonic n >= 0")
    for n in values:
        if n < 0:
            raise InputError("--harmonics", f"harmonics must be integers >= 0, got {n}")
    return values


def modes_config_from_args(args: argparse.Namespace, config: Config) -> ModesConfig:
    """The ``[modes]`` section with the command-line options applied, validated."""
    harmonics = config.modes.harmonics
    if getattr(args, "harmonics", None) is not None:
        harmonics = _parse_harmonics(args.harmonics)
    count = config.modes.count
    if getattr(args, "count", None) is not None:
        try:
            count = int(args.count)
        except ValueError:
            raise InputError("--count", f"must be an integer > 0, got {args.count!r}") from None
        if count <= 0:
            raise InputError("--count", f"must be an integer > 0 (elastic modes), got {count}")
    supports = config.modes.supports
    if getattr(args, "bc", None):
        for bc in args.bc:
            check_support(bc, "--bc")
        supports = tuple(dict.fromkeys(args.bc))
    modes = ModesConfig(harmonics=tuple(dict.fromkeys(harmonics)), count=count, supports=supports)
    modes.validate("modes")
    return modes


def summary_markdown(result: ModalResult, timings: dict[str, float], mesh_info: dict) -> str:
    """Short Markdown summary: mesh, timings, the lowest modes per support and family."""
    lines = ["# cavityrom modes", "",
             f"Mesh: {mesh_info.get('triangles')} P2 triangles, "
             f"{mesh_info.get('unknowns_per_harmonic')} unknowns per harmonic.", "",
             "| step | time (s) |", "|---|---|"]
    lines += [f"| {k} | {v:.2f} |" for k, v in timings.items()]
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


def write_outputs(out: Path, config: Config, result: ModalResult, cmesh: CavityMesh,
                  timings: dict[str, float] | None = None, figures_too: bool = True) -> list[Path]:
    """Write every file of the modes stage for a computed :class:`ModalResult`.

    Parameters
    ----------
    out : Path
        Output folder (created).
    config : Config
        The run's configuration; not read (the record written is ``result.config``), kept so
        that every stage's ``write_outputs(out, config, ...)`` has the same form.
    result : ModalResult
        From :func:`cavityrom.fem.compute_modes` on ``cmesh``.
    cmesh : CavityMesh
        The mesh the shapes live on (written as ``mesh.msh``).
    timings : dict, optional
        Step -> seconds, listed in ``summary.md``.
    figures_too : bool
        Write the PNG figures.

    Returns
    -------
    list of Path
    """
    from . import figures
    from .export import write_vtu
    from .system import harmonic_basis

    timings = dict(timings or {})
    out = Path(out)
    t = time.perf_counter()
    paths = list(result.save(out))
    paths.append(cmesh.save(out / "mesh.msh"))
    mesh, facets = cmesh.to_skfem()
    basis = harmonic_basis(mesh)  # the same dof layout for every harmonic
    paths.append(write_vtu(out / "modes.vtu", result, basis))
    captions = []
    if figures_too:
        with step("figures"):
            paths.append(figures.frequency_chart(result, out / "frequencies.png"))
            captions.append(("Natural frequencies per support and family (marker: harmonic n)",
                             "frequencies.png"))
            for bc in result.supports:
                paths.append(figures.section_shapes(result, basis, bc, out / f"shapes_{bc}.png"))
                captions.append((f"First mode of each family, {bc}: deformed r-z section",
                                 f"shapes_{bc}.png"))
            if result.select(harmonic=1, family="bending"):
                paths.append(figures.bending_3d(result, basis, facets, out / "bending_3d.png"))
                captions.append(("First bending mode (n = 1) of each support, 3-D view",
                                 "bending_3d.png"))
    timings["files and figures"] = time.perf_counter() - t
    text = summary_markdown(result, timings, result.config.get("fe_mesh", {}))
    text += "".join(f"\n{caption}\n\n![{caption}]({name})\n" for caption, name in captions)
    paths.append(write_text(out / "summary.md", text))
    progress(f"modes written to {out}")
    return paths


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """Validate the options, compute the modes, write the files (see the module docstring)."""
    from ..geometry import CavityMesh, build_geometry, mesh_geometry
    from .modal import compute_modes

    modes_cfg = modes_config_from_args(args, config)
    mesh_file = getattr(args, "mesh", None)
    if mesh_file is not None and not Path(mesh_file).is_file():
        raise InputError("--mesh", f"no such file: {mesh_file}")
    timings: dict[str, float] = {}
    t = time.perf_counter()
    if mesh_file is not None:
        with step(f"reading mesh {mesh_file}"):
            cmesh = CavityMesh.load(mesh_file)
    else:
        # validates geometry and mesh size before its first message, then reports its own steps
        cmesh = mesh_geometry(build_geometry(config.geometry), config.mesh.size_mm)
    mesh, facets = cmesh.to_skfem()
    timings["geometry and mesh"] = time.perf_counter() - t
    t = time.perf_counter()
    info = config.to_dict()
    info["modes"] = {"harmonics": list(modes_cfg.harmonics), "count": modes_cfg.count,
                     "supports": list(modes_cfg.supports)}
    if mesh_file is not None:
        info["mesh_file"] = str(mesh_file)
    result = compute_modes(mesh, facets, config.material, modes_cfg.harmonics,
                           modes_cfg.supports, modes_cfg.count, config=info)
    timings["assembly and eigen solves"] = time.perf_counter() - t
    write_outputs(out, config, result, cmesh, timings,
                  figures_too=not getattr(args, "no_figures", False))
