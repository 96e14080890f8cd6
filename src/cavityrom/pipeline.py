"""``cavityrom run``: every registered stage through the stage graph, then the report.

Each stage lives in ``OUT/<stage>/`` with its marker (:mod:`cavityrom.graph`: the digest and a
checksum of every file); a rerun reuses a stage whose marker and files match, a stage found in
the shared cache (:class:`~cavityrom.cache.Cache`) is copied in, and each stage written is
published to the cache so that a later single command (``cavityrom rom``) reuses it. A lock on
``OUT`` keeps a second run from writing into the same folder at the same time. The checks of
every stage and the resource budget run first, here as in the CLI, so a script and the command
refuse the same inputs with the same :class:`~cavityrom.errors.InputError`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .cache import Cache
from .config import Config
from .graph import MARKER, Execution, StageRecord, digests, execute, plan
from .outdir import check_out_dir, output_lock
from .report import Report, Section
from .stage import Stage, source_digest

__all__ = ["StageRecord", "PipelineResult", "run_pipeline", "digests", "build_report", "MARKER"]

logger = logging.getLogger(__name__)


@dataclass
class PipelineResult:
    """Artifacts of every stage, the per-stage records and the report paths."""

    artifacts: dict[str, Any] = field(default_factory=dict)
    records: list[StageRecord] = field(default_factory=list)
    report_md: Path | None = None
    report_html: Path | None = None


def run_pipeline(config: Config, out: str | Path, force: bool = False,
                 stages: Sequence[Stage] | None = None, background: bool = True,
                 cache: Cache | None | bool = True) -> PipelineResult:
    """Run every stage on ``config`` into ``out``, reusing unchanged stages; write the report.

    Parameters
    ----------
    config : Config
        Validated configuration (``load_config()`` gives the built-in TESLA cavity).
    out : str or Path
        Output folder; stage folders and ``report.md`` / ``report.html`` go there.
    force : bool
        Recompute every stage even when its marker matches.
    stages : sequence of Stage, optional
        The stages, upstream first (default: :data:`cavityrom.registry.STAGES`).
    background : bool
        Use the second core: write each stage's files and figures in a child process while the
        next stage computes, and compute side stages (:attr:`Stage.beside`: rf, table2) in
        child processes beside the others. Only on Linux and from a process without other Python
        threads (:func:`cavityrom._fork.can_fork`); otherwise, or with ``False``, the stages run
        one after the other. The files and numbers are the same either way.
    cache : Cache, True or None
        The shared stage cache to fetch from and publish to (True: :meth:`Cache.default`;
        None or False: none).

    Returns
    -------
    PipelineResult

    Raises
    ------
    InputError
        Bad input (every stage's check and the budget, before any work or file), or ``out``
        in use by another run.
    """
    out = check_out_dir(out)
    if cache is True:
        cache = Cache.default()
    the_plan = plan(config, None, None, stages)
    result = PipelineResult()
    t_total = time.perf_counter()
    where = Execution({st.name: out / st.name for st in the_plan.stages}, cache or None)
    with output_lock(out):
        result.artifacts, result.records = execute(the_plan, where, force=force,
                                                   background=background, label="run")
        t0 = time.perf_counter()
        report = build_report(config, out, the_plan.stages, result)
        result.report_md, result.report_html = report.write(out)
    logger.info("report: %s (%.1f s)", result.report_html, time.perf_counter() - t0)
    lines = [f"  {r.name:<9} {'reused' if r.reused else 'computed':<9} {r.elapsed_s:7.1f} s"
             for r in result.records]
    logger.info("timings (a stage's own time, from its start to its files; stages overlap):\n"
                "%s\n  %-19s %7.1f s", "\n".join(lines), "total", time.perf_counter() - t_total)
    return result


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
- **ROM**: longitudinal n = 0 modes only, modal damping zeta = {zeta:g} (mechanical Q = {q});
  actuator = tuner force on the end faces, sensor = mean axial displacement of the left end face.
- **Control**: velocity feedback u = -gamma b^T d(delta)/dt through an observer of the end
  displacement (the correct form of the paper's eqs. 46/52, which print delta).
"""


def build_report(config: Config, out: Path, stages: Sequence[Stage],
                 result: PipelineResult) -> Report:
    """The run report: each stage's sections (from its artifact), assumptions, timings."""
    from . import __version__

    sections: list[Section] = []
    for st in stages:
        sections += st.report(result.artifacts[st.name], out / st.name)
    z = config.rom.damping_ratio
    sections.append(Section("Model assumptions", ASSUMPTIONS.format(
        E=config.material.youngs_modulus_gpa, nu=config.material.poisson_ratio,
        rho=config.material.density_kg_m3, zeta=z, q=f"{1 / (2 * z):g}" if z > 0 else "infinite")))
    timing = "\n".join(
        ["| stage | status | time (s) | hash | folder |", "|---|---|---|---|---|"]
        + [f"| {r.name} | {'reused' if r.reused else 'computed'} | {r.elapsed_s:.1f} | `{r.digest}` | "
           f"`{r.folder.relative_to(out).as_posix()}/` |" for r in result.records])
    sections.append(Section("Stages and timings", timing))
    preamble = (f"cavityrom {__version__} (source `{source_digest()}`): {config.geometry.cells}-cell "
                f"cavity, wall {config.geometry.wall_thickness_mm:g} mm, mesh "
                f"{config.mesh.size_mm:g} mm, config hash `{config.digest()}`. Every number below was "
                "computed by this run or, for stages marked reused under *Stages and timings*, by an "
                "earlier run whose stage hash (its config part, upstream stages and code) is the "
                "same; the stage folders hold the machine-readable files (JSON, CSV) behind it.")
    return Report("cavityrom report", sections, preamble)
