"""``cavityrom run``: every registered stage in turn, reusing unchanged ones, then the report.

Each stage writes into ``OUT/<stage>/`` and, last, a marker ``stage.json`` holding the stage's
digest (:func:`cavityrom.stage.stage_digest`: its declared config part, its upstream digests and
the package source) and a SHA-256 checksum of every file it wrote. A rerun reuses a stage whose
marker matches and whose files all match their checksums, loading its artifact from the files; a
damaged file makes the stage recompute, with a line saying so. A recomputed stage is built in a
temporary folder and swapped in at the end, so a killed run leaves the old files intact. A lock
on ``OUT`` keeps a second run from writing into the same folder at the same time.

The run uses a second core where it can (``background``): a stage's files and figures are written
by a child process while the next stage computes, and the side stages (:attr:`Stage.beside`: rf,
which only modes' neighbour detuning needs, and table2, which nothing needs) compute in child
processes beside the main chain geometry -> modes -> detuning -> rom -> control. Every number is
the same as in a one-after-the-other run: each stage runs the same code on the same inputs.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._fork import BACKGROUND_NICENESS, ForkedTask, can_fork, join_all
from ._io import read_json, write_json
from .config import Config
from .errors import InputError
from .outdir import check_out_dir, output_lock
from .report import Report, Section
from .stage import Stage, source_digest, stage_digest

__all__ = ["StageRecord", "PipelineResult", "run_pipeline", "digests", "build_report", "MARKER"]

logger = logging.getLogger(__name__)

#: the marker file of a finished stage
MARKER = "stage.json"


@dataclass
class StageRecord:
    """What happened to one stage in a run."""

    name: str
    digest: str
    reused: bool
    elapsed_s: float
    folder: Path


@dataclass
class PipelineResult:
    """Artifacts of every stage, the per-stage records and the report paths."""

    artifacts: dict[str, Any] = field(default_factory=dict)
    records: list[StageRecord] = field(default_factory=list)
    report_md: Path | None = None
    report_html: Path | None = None


def digests(config: Config, stages: Sequence[Stage]) -> dict[str, str]:
    """Stage name -> digest for ``config`` (upstream digests feed downstream ones)."""
    out: dict[str, str] = {}
    for st in stages:
        out[st.name] = stage_digest(st, config, out)
    return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _marker_problem(folder: Path, digest: str) -> str | None:
    """None if ``folder`` holds a finished stage of ``digest`` with intact files, else why not."""
    marker = folder / MARKER
    if not marker.is_file():
        return "not computed yet"
    try:
        data = read_json(marker)
        files = data["files"]
        if data.get("digest") != digest:
            return "its inputs or the code changed"
        for name, checksum in files.items():
            path = folder / name
            if not path.is_file():
                return f"file {name} is missing"
            if _sha256(path) != checksum:
                return f"file {name} is damaged or was changed (checksum mismatch)"
    except (InputError, KeyError, TypeError, AttributeError):
        return "its marker is damaged"
    return None


def _cleanup(out: Path, name: str) -> None:
    """Remove the temporary folders of a killed run; bring back an interrupted swap's old folder."""
    for tmp in out.glob(f".{name}.new-*"):
        shutil.rmtree(tmp, ignore_errors=True)
    for old in sorted(out.glob(f".{name}.old-*")):
        if not (out / name).exists():
            os.replace(old, out / name)
        else:
            shutil.rmtree(old, ignore_errors=True)


def _new_folder(out: Path, name: str) -> Path:
    """A fresh temporary folder for stage ``name`` (swapped in by :func:`_write_stage`)."""
    tmp = out / f".{name}.new-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    return tmp


def _write_stage(st: Stage, config: Config, artifact: Any, tmp: Path, out: Path, digest: str,
                 t0: float) -> None:
    """Save ``artifact`` into ``tmp``, write the marker last, and swap ``tmp`` in as the stage
    folder (the old folder stays whole until that moment)."""
    st.save(artifact, tmp)
    files = {p.relative_to(tmp).as_posix(): _sha256(p) for p in sorted(tmp.rglob("*"))
             if p.is_file() and not p.name.startswith(".")}
    elapsed = time.perf_counter() - t0
    write_json(tmp / MARKER, {"stage": st.name, "digest": digest, "code": source_digest(),
                              "config": st.part(config).to_dict(), "upstream": list(st.upstream),
                              "elapsed_s": elapsed, "files": files,
                              "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
    folder, old = out / st.name, out / f".{st.name}.old-{os.getpid()}"
    if folder.exists():
        os.replace(folder, old)
    os.replace(tmp, folder)
    shutil.rmtree(old, ignore_errors=True)
    logger.info("stage %s: done in %.1f s", st.name, elapsed)


class _Run:
    """One run of the stages: the artifacts in memory, and the child processes still writing
    a stage's files or computing a side stage (:attr:`Stage.beside`)."""

    def __init__(self, config: Config, out: Path, stages: Sequence[Stage], wanted: dict[str, str],
                 problems: dict[str, str | None], fork: bool):
        self.config, self.out, self.wanted, self.problems = config, out, wanted, problems
        self.by_name = {st.name: st for st in stages}
        self.fork = fork
        self.artifacts: dict[str, Any] = {}
        self.tasks: dict[str, ForkedTask] = {}
        self.load_s: dict[str, float] = {}

    def _can_fork(self) -> bool:
        return self.fork and can_fork()

    def need(self, name: str) -> Any:
        """The artifact of stage ``name``, waiting for (and loading) a side stage's child."""
        if name not in self.artifacts:
            st = self.by_name[name]
            if name not in self.tasks:
                if self.problems[name] is None:
                    self.reuse(st)
                else:
                    self.launch(st)
            if name not in self.artifacts and self.tasks[name].early:
                self.artifacts[name] = self.tasks[name].early_result()   # as computed
            if name not in self.artifacts:
                self.tasks[name].join()
                t0 = time.perf_counter()
                self.artifacts[name] = st.load(self.out / name, self.inputs(st))
                self.load_s[name] = time.perf_counter() - t0
        return self.artifacts[name]

    def inputs(self, st: Stage) -> dict[str, Any]:
        return {u: self.need(u) for u in st.upstream}

    def reuse(self, st: Stage) -> None:
        folder = self.out / st.name
        logger.info("stage %s: unchanged (hash %s), reusing %s", st.name, self.wanted[st.name],
                    folder)
        t0 = time.perf_counter()
        self.artifacts[st.name] = st.load(folder, self.inputs(st))
        self.load_s[st.name] = time.perf_counter() - t0

    def launch(self, st: Stage) -> None:
        """Compute side stage ``st`` in a child process (or here, when forking is not safe)."""
        if not self._can_fork():
            self.compute(st)
            return
        inputs, part = self.inputs(st), st.part(self.config)
        logger.info("stage %s: computing (%s) into %s, beside the next stages", st.name,
                    self.problems[st.name], self.out / st.name)
        tmp, t0 = _new_folder(self.out, st.name), time.perf_counter()
        awaited = any(st.name in other.upstream for other in self.by_name.values())

        def work(send=None) -> None:
            artifact = st.compute(inputs, part)
            if send is not None:   # a later stage waits for it: hand it over, then write
                send(artifact)
                os.nice(BACKGROUND_NICENESS)
            _write_stage(st, self.config, artifact, tmp, self.out, self.wanted[st.name], t0)

        self.tasks[st.name] = ForkedTask(work, f"stage {st.name}", early=awaited,
                                         niceness=0 if awaited else BACKGROUND_NICENESS)

    def compute(self, st: Stage) -> None:
        """Compute ``st`` here; write its files in a child process while the next stage computes
        (or here, when forking is not safe)."""
        inputs, part = self.inputs(st), st.part(self.config)
        logger.info("stage %s: computing (%s) into %s", st.name, self.problems[st.name],
                    self.out / st.name)
        tmp, t0 = _new_folder(self.out, st.name), time.perf_counter()
        artifact = st.compute(inputs, part)
        self.artifacts[st.name] = artifact
        args = (st, self.config, artifact, tmp, self.out, self.wanted[st.name], t0)
        if self._can_fork():
            self.tasks[st.name] = ForkedTask(lambda: _write_stage(*args), f"stage {st.name}",
                                             niceness=BACKGROUND_NICENESS)
        else:
            _write_stage(*args)

    def join(self, quiet: bool = False) -> None:
        """Wait for every child process; raise the first failure after all have ended (or,
        ``quiet``, only log it: another failure is on its way up, and the side stages still
        computing are stopped, while the writers of finished stages complete)."""
        if quiet:
            for name, task in self.tasks.items():
                if self.by_name[name].beside and name not in self.artifacts:
                    task.terminate()
        join_all(list(self.tasks.values()), quiet=quiet)

    def elapsed_s(self, name: str) -> float:
        if self.problems[name] is None:
            return self.load_s.get(name, 0.0)
        return float(read_json(self.out / name / MARKER)["elapsed_s"])


def run_pipeline(config: Config, out: str | Path, force: bool = False,
                 stages: Sequence[Stage] | None = None,
                 background: bool = True) -> PipelineResult:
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

    Returns
    -------
    PipelineResult

    Raises
    ------
    InputError
        Bad input (before any work or file), or ``out`` in use by another run.
    """
    if stages is None:
        from .registry import STAGES as stages
    from .budget import check_budget

    out = check_out_dir(out)
    check_budget(config, "run")
    seen: set[str] = set()
    for st in stages:  # every check that can fail runs before any work or file
        if not set(st.upstream) <= seen:
            raise ValueError(f"stage {st.name!r} comes before its upstream {st.upstream}")
        seen.add(st.name)
        if st.check is not None:
            st.check(st.part(config))
    wanted = digests(config, stages)
    result = PipelineResult()
    t_total = time.perf_counter()
    with output_lock(out):
        problems = {}
        for st in stages:
            _cleanup(out, st.name)
            problems[st.name] = "--force" if force else _marker_problem(out / st.name,
                                                                         wanted[st.name])
        run = _Run(config, out, stages, wanted, problems, background)
        try:
            for st in stages:
                for side in stages:  # side stages start as soon as their inputs are here
                    if side.beside and problems[side.name] is not None \
                            and side.name not in run.tasks and side.name not in run.artifacts \
                            and all(u in run.artifacts for u in side.upstream):
                        run.launch(side)
                if st.name in run.tasks or st.name in run.artifacts:
                    continue
                if problems[st.name] is None:
                    run.reuse(st)
                elif st.beside:
                    run.launch(st)
                else:
                    run.compute(st)
            for st in stages:
                run.need(st.name)
        except BaseException:
            run.join(quiet=True)   # the finished stages' writers complete; then the failure
            raise
        run.join()
        result.artifacts = {st.name: run.artifacts[st.name] for st in stages}
        result.records = [StageRecord(st.name, wanted[st.name], problems[st.name] is None,
                                      run.elapsed_s(st.name), out / st.name) for st in stages]
        t0 = time.perf_counter()
        report = build_report(config, out, stages, result)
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
