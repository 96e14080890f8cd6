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
from .sensitivity import check_step, sensitivity_table
from .spectrum import covers, probe_harmonic_modes, table2_modes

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
    """Refuse a ModalResult of another geometry, material or mesh, or one that stops below fmax
    for a support and harmonic it holds (n = 0 and 1 are required)."""
    stored = result.config if isinstance(getattr(result, "config", None), dict) else {}
    want = config.to_dict()
    for section in ("geometry", "material", "mesh"):
        if section in stored and stored[section] != want[section]:
            raise InputError(where, f"the modes were computed with a different [{section}] section "
                                    "than this config")
    for bc in supports:
        for n in sorted({0, 1} | {m.harmonic for m in result.modes}):
            if not covers(result.modes, bc, n, fmax_hz):
                raise InputError(where, f"the modes do not reach {fmax_hz:.1f} Hz for {bc}, n = {n}; "
                                        "rerun `cavityrom modes` with a larger --count")


def validate_options(config: Config, fmax_hz: float | None, sensitivity_step: float,
                     sensitivity_size_mm: float | None) -> tuple[float, list[str]]:
    """Check the options of ``table2``; raise :class:`InputError` before anything is written.

    Returns the upper end of the listing and the supports of Table 2 to compare.
    """
    fmax = default_fmax_hz() if fmax_hz is None else float(fmax_hz)
    if not math.isfinite(fmax) or fmax <= table2_max_hz():
        raise InputError("--fmax-hz", f"must exceed the table's largest entry {table2_max_hz()} Hz, got {fmax}")
    check_step(sensitivity_step, "--sensitivity-step")
    if sensitivity_size_mm is not None and not sensitivity_size_mm > 0:
        raise InputError("--sensitivity-size-mm", f"must be > 0 mm, got {sensitivity_size_mm}")
    supports = [bc for bc in config.modes.supports if bc in PAPER_TABLE2_HZ]
    if not supports:
        raise InputError("modes.supports", f"must include at least one of {', '.join(PAPER_TABLE2_HZ)}")
    return fmax, supports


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
    modes_parameter: str = "modes",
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
        for n = 0, 1 (and any other harmonic they hold); n = 2 is probed if absent and added if
        it reaches into the range. ``None`` solves them here (n = 0, 1, n = 2 likewise).
    fmax_hz : float, optional
        Upper end of the listing (default 1.1 × 342.29 Hz).
    sensitivity : bool
        Compute the sensitivity table (8 FE re-solves).
    sensitivity_step, sensitivity_size_mm : float
        Step h in ln p; mesh size of the re-solves (default 3 × ``mesh.size_mm``).
    geometry, cavity_mesh : CavityGeometry, CavityMesh, optional
        The geometry stage's artifacts for this config (built here if not given).
    modes_parameter : str
        The name an :class:`InputError` gives ``result`` (``--modes`` on the command line).

    Returns
    -------
    Table2Comparison
    """
    from ..geometry import build_geometry, mesh_geometry

    fmax, supports = validate_options(config, fmax_hz, sensitivity_step, sensitivity_size_mm)
    if result is not None:
        check_modes_cover(result, config, fmax, supports, where=modes_parameter)
    out = Path(out)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    with step("geometry and mesh"):
        geom = build_geometry(config.geometry) if geometry is None else geometry
        cmesh = mesh_geometry(geom, config.mesh.size_mm) if cavity_mesh is None else cavity_mesh
        mesh, facets = cmesh.to_skfem()
    timings["geometry and mesh"] = time.perf_counter() - t0
    extra = {"total_length_mm": round(float(geom.total_length_mm), 3),
             "mass_kg": round(float(cmesh.mass_kg(config.material.density_kg_m3)), 3)}
    t = time.perf_counter()
    if result is None:
        with step(f"modes of {len(supports)} supports up to {fmax:.1f} Hz"):
            spec = table2_modes(mesh, facets, config.material, supports, config.modes.count, fmax)
        modes, base, harmonics = spec.modes, spec, spec.harmonics
        low2 = spec.lowest_hz.get(("free-free", 2))
    else:
        progress("reusing the computed modes")
        modes, base, harmonics = list(result.modes), result, sorted({m.harmonic for m in result.modes})
        low2 = None
        if 2 not in harmonics:  # the supplied listing is complete only if n = 2 lies above fmax
            with step("probing n = 2 (shell modes)"):
                sub, low2 = probe_harmonic_modes(mesh, facets, config.material, supports,
                                                 config.modes.count, fmax)
            if sub is not None:
                modes, harmonics = modes + sub.modes, harmonics + [2]
    if low2 is not None and 2 not in harmonics:
        extra["shell_modes"] = (f"n = 2 probed: lowest free-free mode {low2:.1f} Hz > "
                                f"{fmax:.1f} Hz (a lower bound for every support), not listed")
    timings["modes"] = time.perf_counter() - t
    extra["harmonics"] = harmonics
    cmp = compare_table2(modes, supports, fmax, assumptions=model_assumptions(config, extra))
    if sensitivity:
        t = time.perf_counter()
        size = 3 * config.mesh.size_mm if sensitivity_size_mm is None else sensitivity_size_mm
        with step(f"sensitivity table (central differences, 8 FE re-solves on a {size:g} mm mesh)"):
            cmp.sensitivity = sensitivity_table(config, supports, step=sensitivity_step, size_mm=size,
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
    """``cavityrom table2``: read ``--modes`` if given, then :func:`make_table2` (which checks
    every option before it writes anything)."""
    loaded = None
    if args.modes is not None:
        from ..fem import ModalResult

        loaded = ModalResult.load(args.modes)
        progress(f"reusing modes from {args.modes}")
    make_table2(config, out, result=loaded, fmax_hz=args.fmax_hz,
                sensitivity=not args.no_sensitivity, sensitivity_step=args.sensitivity_step,
                sensitivity_size_mm=args.sensitivity_size_mm, modes_parameter="--modes")
