"""``cavityrom run``: the whole job, geometry -> modes -> table2 -> rom -> control -> report.

Each stage writes into its own folder ``OUT/<stage>/`` and, last of all, a marker
``OUT/<stage>/stage.json`` holding a content hash of the config sections the stage depends on
(and those of every stage before it) and of the code version. A rerun with the same config and
``--out`` reuses every stage whose marker matches and whose files are all there, loading its
artifacts from the files; ``--force`` recomputes. All files are written atomically and the marker
is removed before a stage is recomputed, so a run that is killed mid-way leaves nothing that a
rerun would trust.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import __version__
from ._io import read_json, write_json
from ._progress import progress
from .config import Config
from .errors import InputError

__all__ = ["STAGES", "StageRecord", "PipelineResult", "stage_digest", "run_pipeline",
           "add_arguments", "run"]

#: stage -> config sections it reads (a stage also depends on every stage before it)
STAGES: dict[str, tuple[str, ...]] = {
    "geometry": ("geometry", "mesh"),
    "modes": ("material", "modes"),
    "table2": (),
    "rom": ("rom",),
    "control": ("control",),
}


def stage_digest(config: Config, stage: str) -> str:
    """Hash of the code version and of the config sections ``stage`` and its upstream read."""
    names = list(STAGES)
    sections: dict[str, Any] = {}
    data = config.to_dict()
    for name in names[: names.index(stage) + 1]:
        for sec in STAGES[name]:
            sections[sec] = data[sec]
    text = json.dumps({"version": __version__, "stage": stage, "config": sections}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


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


def _marker_ok(folder: Path, digest: str) -> bool:
    marker = folder / "stage.json"
    if not marker.is_file():
        return False
    try:
        data = read_json(marker)
    except InputError:
        return False
    return (data.get("digest") == digest
            and all((folder / f).is_file() for f in data.get("files", [])))


def _run_stage(name: str, config: Config, out: Path, force: bool, upstream: dict[str, Any],
               compute: Callable[..., Any], load: Callable[..., Any]) -> tuple[Any, StageRecord]:
    folder = out / name
    digest = stage_digest(config, name)
    t0 = time.perf_counter()
    if not force and _marker_ok(folder, digest):
        progress(f"stage {name}: unchanged (hash {digest}), reusing {folder}")
        artifact = load(folder, config, upstream)
        return artifact, StageRecord(name, digest, True, time.perf_counter() - t0, folder)
    progress(f"stage {name}: computing into {folder}")
    marker = folder / "stage.json"
    if marker.exists():
        marker.unlink()  # the old results must not be trusted while they are rewritten
    folder.mkdir(parents=True, exist_ok=True)
    before = {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}
    artifact = compute(folder, config, upstream)
    elapsed = time.perf_counter() - t0
    # files of an earlier run that this one did not rewrite belong to another config: remove
    # them, so that neither the marker nor the report (which shows every PNG) lists them
    for path, mtime in before.items():
        if path.is_file() and path.stat().st_mtime_ns == mtime:
            path.unlink()
    files = sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                   if p.is_file() and p.name != "stage.json" and not p.name.startswith("."))
    write_json(marker, {"stage": name, "digest": digest, "version": __version__,
                        "elapsed_s": elapsed, "files": files,
                        "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
    progress(f"stage {name}: done in {elapsed:.1f} s")
    return artifact, StageRecord(name, digest, False, elapsed, folder)


def run_pipeline(config: Config, out: str | Path, force: bool = False) -> PipelineResult:
    """Run every stage on ``config`` into ``out``, reusing unchanged stages; write the report.

    Parameters
    ----------
    config : Config
        Validated configuration (``load_config()`` gives the built-in TESLA cavity).
    out : str or Path
        Output folder; stage folders and ``report.md`` / ``report.html`` go there.
    force : bool
        Recompute every stage even when its marker matches.
    """
    from . import stages

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", f"{out} exists and is not a folder")
    stages.check_inputs(config)  # every check that can fail runs before any work or file
    result = PipelineResult()
    t_total = time.perf_counter()
    for name in STAGES:
        compute, load = stages.STAGE_FUNCTIONS[name]
        artifact, record = _run_stage(name, config, out, force, result.artifacts, compute, load)
        result.artifacts[name] = artifact
        result.records.append(record)
    t0 = time.perf_counter()
    report = stages.build_report(config, out, result.artifacts, result.records)
    result.report_md, result.report_html = report.write(out)
    progress(f"report: {result.report_html} ({time.perf_counter() - t0:.1f} s)")
    lines = [f"  {r.name:<9} {'reused' if r.reused else 'computed':<9} {r.elapsed_s:7.1f} s"
             for r in result.records]
    progress("timings:\n" + "\n".join(lines)
             + f"\n  {'total':<19} {time.perf_counter() - t_total:7.1f} s")
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", action="store_true", help="recompute every stage")


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    run_pipeline(config, out, force=args.force)
