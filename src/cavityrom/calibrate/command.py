"""``cavityrom calibrate``: fit config keys to measured or reference frequencies.

Examples
--------
``cavityrom calibrate --targets table2 --vary geometry.wall_thickness_mm --vary material.youngs_modulus_gpa --out out/calibrate``

``cavityrom calibrate --targets tap_test.csv --vary geometry.end_mass_kg=0:3 --workers 2 --out out/cal``
"""

from __future__ import annotations

import argparse
import contextlib
import logging
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..config import Config
from ..errors import InputError

__all__ = ["add_arguments", "run", "CalibrationJob", "prepare_job", "run_job"]

logger = logging.getLogger(__name__)

#: largest --max-iterations
MAX_ITERATIONS = 200


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom calibrate`` (the common ones come from :mod:`cavityrom.cli`)."""
    parser.add_argument("--targets", required=True, metavar="FILE|table2",
                        help="CSV with support,frequency_hz[,family,harmonic,weight], or `table2` "
                             "(the paper's non-zero Table 2 entries)")
    parser.add_argument("--vary", action="append", default=[], metavar="KEY[=lo:hi]",
                        help="a real-valued config key to fit (repeatable; KEY[i] for one list "
                             "item); default bounds ±20 %% of the start within the key's range")
    parser.add_argument("--workers", default="0", metavar="N",
                        help="0 (default): every FE solve in this process (its (harmonic, support) "
                             "solves as threads); N: the Jacobian's solves on a Dask LocalCluster "
                             "of N workers (pays off for several geometric parameters or a large "
                             "mesh, see bench/bench_calibrate.py)")
    parser.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                        help="run the Jacobian's solves on a running Dask scheduler")
    parser.add_argument("--step", default="0.01", metavar="H",
                        help="central-difference step as a fraction of each range (default 0.01)")
    parser.add_argument("--max-iterations", default="30", metavar="N",
                        help="most Gauss-Newton iterations (default 30)")


def _number(value: Any, parameter: str, lo: float, hi: float, integer: bool = False) -> float:
    try:
        x = int(value) if integer else float(value)
    except (TypeError, ValueError):
        raise InputError(parameter, f"must be {'an integer' if integer else 'a number'} in "
                                    f"[{lo:g}, {hi:g}], got {value!r}") from None
    if not lo <= x <= hi:
        raise InputError(parameter, f"must be in [{lo:g}, {hi:g}], got {value!r}")
    return x


@dataclass(frozen=True)
class CalibrationJob:
    """A checked calibration: the config (modes.supports cut to the targets'), targets, parameters."""

    config: Config
    targets: tuple
    parameters: tuple
    step: float
    max_iterations: int
    workers: int
    scheduler: str | None
    source: str


def prepare_job(config: Config, targets: str, vary: Sequence[str], workers: Any = 0,
                scheduler: str | None = None, step: Any = 0.01, max_iterations: Any = 30
                ) -> CalibrationJob:
    """Every check of the command, before any work (raises :class:`InputError` naming it)."""
    from .parameters import check_box, parse_vary
    from .targets import check_targets, read_targets

    step_ = _number(step, "--step", 1e-6, 0.5)
    iterations = int(_number(max_iterations, "--max-iterations", 1, MAX_ITERATIONS, True))
    from ..sweep.engine import check_scheduler_address, check_workers

    workers_ = check_workers(workers, "--workers", minimum=0) or 0
    if scheduler is not None:
        check_scheduler_address(scheduler)
    ts = read_targets(targets)
    check_targets(ts, config.modes.supports, config.modes.harmonics, config.modes.count)
    if not vary:
        raise InputError("--vary", "name at least one config key to fit")
    params = [parse_vary(v, config) for v in vary]
    labels = [p.label for p in params]
    for p in params:
        if labels.count(p.label) > 1 or (p.item is None and p.is_list and any(
                q.key == p.key and q is not p for q in params)):
            raise InputError("--vary", f"{p.label} is varied twice")
    check_box(config, params)
    used = tuple(bc for bc in config.modes.supports if any(t.support == bc for t in ts))
    cfg = config.replace(modes=replace(config.modes, supports=used))
    if scheduler is not None:
        from ..sweep.engine import check_scheduler

        check_scheduler(scheduler)
    return CalibrationJob(cfg, tuple(ts), tuple(params), step_, iterations, workers_, scheduler,
                          "targets: " + targets)


#: loggers whose per-solve messages (meshing, assembly, eigen solves) the command keeps quiet;
#: its progress is one line per iteration
_PER_SOLVE_LOGGERS = ("cavityrom.geometry", "cavityrom.fem", "cavityrom.compare")


@contextlib.contextmanager
def _quiet_solves() -> Iterator[None]:
    saved = {}
    for name in _PER_SOLVE_LOGGERS:
        log = logging.getLogger(name)
        saved[name] = log.level
        log.setLevel(logging.WARNING)
    try:
        yield
    finally:
        for name, level in saved.items():
            logging.getLogger(name).setLevel(level)


def run_job(job: CalibrationJob):
    """Run a prepared job (serial, or on Dask when ``workers`` or ``scheduler`` is given)."""
    from .driver import calibrate
    from .model import DaskEvaluator

    kw = dict(step=job.step, max_iterations=job.max_iterations)
    if job.workers or job.scheduler:
        with DaskEvaluator.connect(job.workers or None, job.scheduler) as ev:
            return calibrate(job.config, job.targets, job.parameters, evaluator=ev, **kw)
    return calibrate(job.config, job.targets, job.parameters, **kw)


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """Check everything, fit, then write calibration.json, calibrated.toml, targets.png, summary.md."""
    from ..outdir import check_out_dir, output_lock
    from .report import save_outputs

    out = check_out_dir(out)
    job = prepare_job(config, args.targets, args.vary, args.workers, args.scheduler, args.step,
                      args.max_iterations)
    logger.info("calibrate: %d targets, %d parameters (%s)%s", len(job.targets),
                len(job.parameters), ", ".join(p.label for p in job.parameters),
                f", Jacobian on {job.workers or 'the scheduler'} Dask workers"
                if job.workers or job.scheduler else "")
    with output_lock(out):
        with _quiet_solves():
            result = run_job(job)
        # calibrated.toml keeps the user's supports: the fit only computed the targets' ones
        result.config = config
        save_outputs(result, out, source=job.source)
    logger.info("calibration written to %s", out)
