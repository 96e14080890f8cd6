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
import logging
import time
from pathlib import Path

from .._progress import timed
from ..config import Config, ModesConfig
from ..errors import InputError
from ..outdir import check_out_dir, output_lock
from .supports import SUPPORTS, check_support

__all__ = ["add_arguments", "run", "modes_config_from_args"]

logger = logging.getLogger(__name__)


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


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """Validate the options, compute the modes, write the files (see the module docstring)."""
    from ..geometry import Cavity, CavityMesh, build, build_geometry
    from .stage import save_outputs, solve

    out = check_out_dir(out)
    config = config.replace(modes=modes_config_from_args(args, config))
    mesh_file = getattr(args, "mesh", None)
    if mesh_file is not None and not Path(mesh_file).is_file():
        raise InputError("--mesh", f"no such file: {mesh_file}")
    t = time.perf_counter()
    if mesh_file is not None:
        geom = build_geometry(config.geometry)
        with timed(logger, f"reading mesh {mesh_file}"):
            cmesh = CavityMesh.load(mesh_file)
        rho = config.material.density_kg_m3
        cavity = Cavity(geometry=geom, mesh=cmesh, density_kg_m3=rho, mass_kg=cmesh.mass_kg(rho),
                        contour_mass_kg=geom.contour_mass_kg(rho), outer_offset_error=None)
    else:
        cavity = build(config)  # validates geometry and mesh size before its first message
    elapsed = time.perf_counter() - t
    result = solve(cavity, config)
    result.timings = {"geometry and mesh": elapsed, **result.timings}
    if mesh_file is not None:
        result.config["mesh_file"] = str(mesh_file)
    with output_lock(out):
        save_outputs(result, out, figures=not getattr(args, "no_figures", False))
