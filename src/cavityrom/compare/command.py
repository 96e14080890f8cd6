"""``cavityrom table2``: the computed modes against the paper's Table 2 and the measured lines.

Computes the modes of all four supports (n = 0, 1, and n = 2 if it reaches below the top of the
table) up to 10 % above the table's largest entry, matches the paper's 24 entries one-to-one,
scores the spectra against the measured microphonic lines, tabulates the sensitivity to the
unknowns of the paper's model, and writes into ``--out``:

``table2.csv``, ``table2.md``, ``table2.json``, ``listing.csv``, ``lines.csv``,
``sensitivity.csv``, ``table2.png``, ``lines.png``, ``summary.md``.

Example
-------
``cavityrom table2 --out out/table2`` (built-in TESLA cavity);
``cavityrom table2 --set mesh.size_mm=3 --no-sensitivity --out /tmp/t2`` (quick look).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from .._io import write_text
from .._progress import progress, step
from ..config import Config
from ..errors import InputError
from .comparison import Table2Comparison, compare_table2, default_fmax_hz
from .figures import plot_lines, plot_table2
from .reference import PAPER_TABLE2_HZ, table2_max_hz
from .report import model_assumptions, summary_markdown, table2_markdown
from .sensitivity import sensitivity_table
from .spectrum import covers, table2_modes

__all__ = ["add_arguments", "run", "validate_options", "make_table2", "check_modes_cover"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom table2`` (common ones are added by :mod:`cavityrom.cli`)."""
    parser.add_argument("--fmax-hz", type=float, default=None,
                        help=f"upper end of the listing (default: 1.1 x {table2_max_hz()} Hz, "
                             "the table's largest entry)")
    parser.add_argument("--modes", metavar="DIR", default=None,
                        help="reuse modes.json from a `cavityrom modes` run of the same config "
                             "instead of solving again")
    parser.add_argument("--no-sensitivity", action="store_true",
                        help="skip the sensitivity table (it costs 8 extra FE solves)")
    parser.add_argument("--sensitivity-step", type=float, default=0.05,
                        help="relative step h in ln p of the central differences (default 0.05)")
    parser.add_argument("--sensitivity-size-mm", type=float, default=None,
                        help="mesh size of the sensitivity re-solves (default: 3 x mesh.size_mm; "
                             "the log-derivatives barely depend on it)")


def check_modes_cover(result, config: Config, fmax_hz: float, supports, where: str = "--modes") -> None:
    """Refuse a ModalResult of another geometry, material or mesh, or one that stops below fmax."""
    stored = result.config if isinstance(getattr(result, "config", None), dict) else {}
    want = config.to_dict()
    for section in ("geometry", "material", "mesh"):
        if section in stored and stored[section] != want[section]:
            raise InputError(where, f"the modes were computed with a different [{section}] section "
                                    "than this config")
    for bc in supports:
        for n in (0, 1):
            if not covers(result.modes, bc, n, fmax_hz):
                raise InputError(where, f"the modes do not reach {fmax_hz:.1f} Hz for {bc}, n = {n}; "
                                        "rerun `cavityrom modes` with a larger --count")


def validate_options(args: argparse.Namespace, config: Config) -> dict:
    """Check the sub-command's options; raise :class:`InputError` before anything is written."""
    fmax = default_fmax_hz() if getattr(args, "fmax_hz", None) is None else float(args.fmax_hz)
    if not math.isfinite(fmax) or fmax <= table2_max_hz():
        raise InputError("--fmax-hz", f"must exceed the table's largest entry {table2_max_hz()} Hz, got {fmax}")
    step_ = float(getattr(args, "sensitivity_step", 0.05))
    if not 0 < step_ <= 0.3:
        raise InputError("--sensitivity-step", f"must lie in (0, 0.3], got {step_}")
    size = getattr(args, "sensitivity_size_mm", None)
    if size is not None and not size > 0:
        raise InputError("--sensitivity-size-mm", f"must be > 0 mm, got {size}")
    supports = [bc for bc in config.modes.supports if bc in PAPER_TABLE2_HZ]
    if not supports:
        raise InputError("modes.supports", f"must include at least one of {', '.join(PAPER_TABLE2_HZ)}")
    loaded = None
    if getattr(args, "modes", None) is not None:
        from ..fem import ModalResult

        loaded = ModalResult.load(args.modes)
        check_modes_cover(loaded, config, fmax, supports)
    return {"fmax_hz": fmax, "step": step_, "size_mm": size, "supports": supports, "loaded": loaded}


def make_table2(
    config: Config,
    out: str | Path,
    result=None,
    fmax_hz: float | None = None,
    sensitivity: bool = True,
    sensitivity_step: float = 0.05,
    sensitivity_size_mm: float | None = None,
    geometry=None,
    cavity_mesh=None,
) -> Table2Comparison:
    """The whole ``table2`` job as a function (for ``cavityrom run`` and scripts).

    Parameters
    ----------
    config : Config
        The model; ``config.modes.supports`` chooses the Table 2 columns.
    out : path
        Output folder (created; files written atomically).
    result : ModalResult, optional
        Modes already computed for this config (e.g. by ``cavityrom modes``) reaching ``fmax_hz``
        for n = 0, 1; ``None`` solves them here (n = 0, 1, n = 2 if it reaches into the range).
    fmax_hz : float, optional
        Upper end of the listing (default 1.1 × 342.29 Hz).
    sensitivity : bool
        Compute the sensitivity table (8 FE re-solves).
    sensitivity_step, sensitivity_size_mm : float
        Step h in ln p; mesh size of the re-solves (default 3 × ``mesh.size_mm``).
    geometry, cavity_mesh : CavityGeometry, CavityMesh, optional
        The geometry stage's artifacts for this config (built here if not given).

    Returns
    -------
    Table2Comparison
    """
    from ..geometry import build_geometry, mesh_geometry

    args = argparse.Namespace(fmax_hz=fmax_hz, sensitivity_step=sensitivity_step,
                              sensitivity_size_mm=sensitivity_size_mm, modes=None)
    opts = validate_options(args, config)
    fmax, supports = opts["fmax_hz"], opts["supports"]
    if result is not None:
        check_modes_cover(result, config, fmax, supports, where="modes")
    out = Path(out)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    with step("geometry and mesh"):
        geom = build_geometry(config.geometry) if geometry is None else geometry
        cmesh = mesh_geometry(geom, config.mesh.size_mm) if cavity_mesh is None else cavity_mesh
    timings["geometry and mesh"] = time.perf_counter() - t0
    extra = {"total_length_mm": round(float(geom.total_length_mm), 3),
             "mass_kg": round(float(cmesh.mass_kg(config.material.density_kg_m3)), 3)}
    t = time.perf_counter()
    if result is not None:
        progress("reusing the computed modes")
        modes, base, harmonics = list(result.modes), result, sorted({m.harmonic for m in result.modes})
        if 2 not in harmonics:
            extra["shell_modes"] = "n = 2 not probed (modes supplied without it)"
    else:
        mesh, facets = cmesh.to_skfem()
        with step(f"modes of {len(supports)} supports up to {fmax:.1f} Hz"):
            spec = table2_modes(mesh, facets, config.material, supports, config.modes.count, fmax,
                                config=config.to_dict())
        modes, base, harmonics = spec.modes, spec, spec.harmonics
        low2 = [v for (bc, n), v in spec.lowest_hz.items() if n == 2]
        if low2 and 2 not in harmonics:
            extra["shell_modes"] = (f"n = 2 probed: lowest free-free mode {min(low2):.1f} Hz > "
                                    f"{fmax:.1f} Hz (a lower bound for every support), not listed")
    timings["modes"] = time.perf_counter() - t
    extra["harmonics"] = harmonics
    cmp = compare_table2(modes, supports, fmax, assumptions=model_assumptions(config, extra))
    if sensitivity:
        t = time.perf_counter()
        size = 3 * config.mesh.size_mm if opts["size_mm"] is None else opts["size_mm"]
        with step(f"sensitivity table (central differences, 8 FE re-solves on a {size:g} mm mesh)"):
            cmp.sensitivity = sensitivity_table(config, supports, step=opts["step"], size_mm=size,
                                                base=base)
        cmp.assumptions["sensitivity_mesh_size_mm"] = round(size, 6)
        timings["sensitivity"] = time.perf_counter() - t
    with step(f"writing {out}"):
        files = [p.name for p in cmp.save(out)]
        files.append(write_text(out / "table2.md", table2_markdown(cmp)).name)
        files.append(plot_table2(cmp, out / "table2.png").name)
        files.append(plot_lines(cmp, out / "lines.png").name)
        timings["total"] = time.perf_counter() - t0
        write_text(out / "summary.md", summary_markdown(cmp, timings, files + ["summary.md"]))
    progress(cmp.verdict.text)
    return cmp


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """``cavityrom table2``: validate the options, then :func:`make_table2`."""
    opts = validate_options(args, config)
    if opts["loaded"] is not None:
        progress(f"reusing modes from {args.modes}")
    make_table2(config, out, result=opts["loaded"], fmax_hz=opts["fmax_hz"],
                sensitivity=not args.no_sensitivity, sensitivity_step=opts["step"],
                sensitivity_size_mm=opts["size_mm"])
