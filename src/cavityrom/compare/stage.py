"""The compare stage: :func:`table2` of a modal result, its files and report section.

:func:`table2` takes the fem stage's :class:`~cavityrom.fem.ModalResult` alone: the model it
describes (geometry, mesh, material, modes) comes from the result's provenance and its mesh from
the attached cavity, so the comparison cannot mix two configurations.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path
from typing import Any

from .._io import write_text
from .._progress import timed
from ..config import config_from_dict
from ..errors import InputError
from ..fem.springs import model_spring
from ..paper import PAPER_TABLE2_HZ, table2_max_hz
from ..report import Figure, Section
from ..stage import ConfigPart, Option, Stage
from .comparison import Table2Comparison, compare_table2, default_fmax_hz
from .figures import plot_lines, plot_table2
from .report import model_assumptions, summary_markdown, table2_markdown
from .sensitivity import check_step, sensitivity_table
from .spectrum import covers, probe_harmonic_modes, table2_modes

__all__ = ["table2", "save_outputs", "validate_options", "model_part", "STAGE"]

logger = logging.getLogger(__name__)

#: the config sections behind a modal result (its provenance), all that the comparison reads
MODEL_SECTIONS = ("geometry", "mesh", "material", "modes")
#: recorded by the modes stage since the end spring (issue 13); absent from older artifacts
OPTIONAL_MODEL_SECTIONS = ("supports",)


def model_part(modes) -> ConfigPart:
    """The model behind ``modes`` (its recorded geometry, mesh, material, modes sections)."""
    missing = [s for s in MODEL_SECTIONS if s not in modes.config]
    if missing:
        raise InputError("modes", f"the modal result does not record its {', '.join(missing)} "
                                  "section(s); recompute it with this version")
    sections = MODEL_SECTIONS + tuple(s for s in OPTIONAL_MODEL_SECTIONS if s in modes.config)
    return ConfigPart(config_from_dict({s: modes.config[s] for s in sections}), sections)


def validate_options(supports, fmax_hz: float | None, sensitivity_step: float,
                     sensitivity_size_mm: float | None) -> tuple[float, list[str]]:
    """Check the options of ``table2``; return the upper end of the listing and the supports."""
    fmax = default_fmax_hz() if fmax_hz is None else float(fmax_hz)
    if not math.isfinite(fmax) or fmax <= table2_max_hz():
        raise InputError("--fmax-hz", f"must exceed the table's largest entry {table2_max_hz()} Hz, got {fmax}")
    check_step(sensitivity_step, "--sensitivity-step")
    if sensitivity_size_mm is not None and not (math.isfinite(sensitivity_size_mm)
                                                and sensitivity_size_mm > 0):
        raise InputError("--sensitivity-size-mm", f"must be > 0 mm, got {sensitivity_size_mm}")
    supports = [bc for bc in supports if bc in PAPER_TABLE2_HZ]
    if not supports:
        raise InputError("modes.supports", f"must include at least one of {', '.join(PAPER_TABLE2_HZ)}")
    return fmax, supports


def _covers_all(modes, supports, fmax: float) -> bool:
    return all(covers(modes.modes, bc, n, fmax)
               for bc in supports for n in sorted({0, 1} | set(modes.harmonics)))


def table2(modes, fmax_hz: float | None = None, sensitivity: bool = True,
           sensitivity_step: float = 0.05,
           sensitivity_size_mm: float | None = None) -> Table2Comparison:
    """The computed modes against the paper's Table 2 and the measured lines.

    Parameters
    ----------
    modes : ModalResult
        From :func:`cavityrom.fem.solve` (or loaded, with its cavity attached). Where it stops
        below ``fmax_hz`` for a support or harmonic, the listing is solved anew on its mesh; n = 2
        is probed if absent and added if it reaches into the range.
    fmax_hz : float, optional
        Upper end of the listing (default 1.1 × 342.29 Hz, the table's largest entry).
    sensitivity : bool
        Tabulate d ln f / d ln p of the first modes (E and ρ by eigenvalue derivatives, 4 FE re-solves for the geometry).
    sensitivity_step, sensitivity_size_mm : float
        Step h in ln p; mesh size of the re-solves (default 3 × the modes' mesh size).

    Returns
    -------
    Table2Comparison
    """
    config = model_part(modes)
    fmax, supports = validate_options(config.modes.supports, fmax_hz, sensitivity_step,
                                      sensitivity_size_mm)
    cavity = modes.cavity
    if cavity is None:
        raise InputError("modes", "no cavity attached to the modal result")
    mesh, facets = cavity.to_skfem()
    end_mass = tuple(config.geometry.end_mass_kg)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    extra: dict[str, Any] = {"total_length_mm": round(float(cavity.geometry.total_length_mm), 3),
                             "mass_kg": round(float(cavity.mesh.mass_kg(config.material.density_kg_m3)), 3)}
    if _covers_all(modes, supports, fmax):
        logger.info("reusing the computed modes")
        listed, base, harmonics = list(modes.modes), modes, sorted(modes.harmonics)
        low2 = None
        if 2 not in harmonics:  # the listing is complete only if n = 2 lies above fmax
            with timed(logger, "probing n = 2 (shell modes)"):
                sub, low2 = probe_harmonic_modes(mesh, facets, config.material, supports,
                                                 config.modes.count, fmax, end_mass_kg=end_mass)
            if sub is not None:
                listed, harmonics = listed + sub.modes, harmonics + [2]
    else:
        logger.info("the computed modes stop below %.1f Hz; solving the listing anew", fmax)
        with timed(logger, f"modes of {len(supports)} supports up to {fmax:.1f} Hz"):
            spec = table2_modes(mesh, facets, config.material, supports, config.modes.count, fmax,
                                end_mass_kg=end_mass, end_spring_n_per_m=model_spring(config))
        listed, base, harmonics = spec.modes, spec, spec.harmonics
        low2 = spec.lowest_hz.get(("free-free", 2))
    if low2 is not None and 2 not in harmonics:
        extra["shell_modes"] = (f"n = 2 probed: lowest free-free mode {low2:.1f} Hz > "
                                f"{fmax:.1f} Hz (a lower bound for every support), not listed")
    timings["modes"] = time.perf_counter() - t0
    extra["harmonics"] = harmonics
    cmp = compare_table2(listed, supports, fmax, assumptions=model_assumptions(config, extra))
    if sensitivity:
        t = time.perf_counter()
        size = 3 * config.mesh.size_mm if sensitivity_size_mm is None else sensitivity_size_mm
        with timed(logger, f"sensitivity table (E, rho by eigenvalue derivatives; the rest by "
                           f"central differences on a {size:g} mm mesh)"):
            cmp.sensitivity = sensitivity_table(config, supports, step=sensitivity_step,
                                                size_mm=size, base=base)
        cmp.assumptions["sensitivity_mesh_size_mm"] = round(size, 6)
        timings["sensitivity"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    cmp.timings = timings
    logger.info(cmp.verdict.text)
    return cmp


FIGURES = (("Computed modes against Table 2", "table2.png"),
           ("Measured microphonic lines and the nearest computed modes", "lines.png"))


def save_outputs(cmp: Table2Comparison, folder: str | Path) -> list[Path]:
    """``table2.csv/.md/.json``, ``listing.csv``, ``lines.csv``, ``sensitivity.csv``, figures, summary."""
    folder = Path(folder)
    with timed(logger, f"writing {folder}"):
        paths = list(cmp.save(folder))
        paths.append(write_text(folder / "table2.md", table2_markdown(cmp)))
        paths.append(plot_table2(cmp, folder / "table2.png"))
        paths.append(plot_lines(cmp, folder / "lines.png"))
        files = [p.name for p in paths] + ["summary.md"]
        paths.append(write_text(folder / "summary.md", summary_markdown(cmp, cmp.timings, files)))
    return paths


def _report(cmp: Table2Comparison, folder: Path) -> list[Section]:
    text = summary_markdown(cmp, cmp.timings, heading=False)
    return [Section("Table 2 of the paper and the measured microphonic lines", text,
                    [Figure(folder / name, caption) for caption, name in FIGURES])]


#: harmonics the listing solves or probes (n = 2 when it reaches below the top of the table)
LISTED_HARMONICS = (0, 1, 2)
#: the largest --fmax-hz: the listing doubles its mode count until it reaches fmax
MAX_FMAX_HZ = 5000.0


def _check(config, options) -> None:
    """The options, a mesh that resolves the harmonics the listing reaches (n = 0, 1, and the
    n = 2 probe), and a mesh of the sensitivity re-solves that fits the budget."""
    from dataclasses import replace

    from ..config import validate_value
    from ..geometry.budget import check_budget, check_harmonics, estimate_work

    check_harmonics(LISTED_HARMONICS, config.geometry, config.mesh.size_mm, "mesh.size_mm")

    fmax, _ = validate_options(config.modes.supports, options.get("fmax_hz"),
                               options.get("sensitivity_step", 0.05),
                               options.get("sensitivity_size_mm"))
    if fmax > MAX_FMAX_HZ:
        raise InputError("--fmax-hz", f"must be at most {MAX_FMAX_HZ:g} Hz (the listing "
                                      f"compares with Table 2, which ends at {table2_max_hz()} Hz), "
                                      f"got {fmax:g}")
    size = options.get("sensitivity_size_mm")
    if size is not None and options.get("sensitivity", True):
        try:
            size = validate_value("mesh.size_mm", size)
            coarse = replace(config, mesh=replace(config.mesh, size_mm=float(size)))
            check_budget(coarse, "table2", lambda cfg: [estimate_work(cfg, harmonics=None)])
        except InputError as exc:
            raise InputError("--sensitivity-size-mm", exc.message) from None


def _estimate(config, options):
    from ..geometry.budget import estimate_work

    extra = ("n = 2 probe",) + (("sensitivity",) if options.get("sensitivity", True) else ())
    return estimate_work(config, extra=extra, label="table2")


def _compute(inputs, part, options) -> Table2Comparison:
    return table2(inputs["modes"], fmax_hz=options["fmax_hz"], sensitivity=options["sensitivity"],
                  sensitivity_step=options["sensitivity_step"],
                  sensitivity_size_mm=options["sensitivity_size_mm"])


OPTIONS = (
    Option("fmax_hz", f"upper end of the listing (default: 1.1 x {table2_max_hz()} Hz, the "
           "table's largest entry)", type=float),
    Option("modes", "reuse the modes (modes.json, modes.npz, mesh.msh) of a `cavityrom modes` "
           "run instead of solving again", metavar="DIR", given="modes"),
    Option("sensitivity", "skip the sensitivity table (it costs 4 extra FE solves)", type=bool,
           default=True, flag="--no-sensitivity"),
    Option("sensitivity_step", "relative step h in ln p of the central differences",
           type=float, default=0.05),
    Option("sensitivity_size_mm", "mesh size of the sensitivity re-solves (default: 3 x "
           "mesh.size_mm; the log-derivatives barely depend on it)", type=float),
)

STAGE = Stage(name="table2", title="Table 2", reads=(), upstream=("modes",),
              compute=_compute, save=lambda cmp, folder, options: save_outputs(cmp, folder),
              load=lambda folder, inputs: Table2Comparison.load(folder), report=_report,
              check=_check, estimate=_estimate, options=OPTIONS, command="table2",
              help="compare the modes with the paper's Table 2 and the measured lines",
              beside=True)
