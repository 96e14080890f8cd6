"""A calibration job: every check of ``cavityrom calibrate`` before any work, then the fit.

:func:`prepare_job` turns the command's options (or the same values from Python) into a checked
:class:`CalibrationJob`, raising :class:`~cavityrom.errors.InputError` naming the option;
:func:`run_job` runs it, serially or on Dask.

Examples
--------
>>> from cavityrom.config import load_config
>>> job = prepare_job(load_config(), "table2", ["material.youngs_modulus_gpa"])
>>> [p.label for p in job.parameters], job.max_iterations, job.workers
(['material.youngs_modulus_gpa'], 30, 0)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from ..config import Config
from ..errors import InputError

__all__ = ["CalibrationJob", "prepare_job", "run_job", "MAX_ITERATIONS"]

#: largest --max-iterations
MAX_ITERATIONS = 200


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

    #: the config to fit, its ``modes.supports`` cut to the supports the targets name
    config: Config
    #: the :class:`~cavityrom.calibrate.targets.Target` s to fit
    targets: tuple
    #: the :class:`~cavityrom.calibrate.parameters.Parameter` s varied
    parameters: tuple
    #: central-difference step, a fraction of each parameter's range
    step: float
    #: most Gauss-Newton iterations
    max_iterations: int
    #: Dask workers of a LocalCluster for the Jacobian (0: in this process)
    workers: int
    #: address of a running Dask scheduler, or None
    scheduler: str | None
    #: where the targets came from, recorded in the outputs
    source: str
    #: "full" (FE solves) or "reduced" (a certified reduced-basis model of the bounds)
    method: str = "full"
    #: relative frequency error of the reduced method
    rb_tolerance: float | None = None


def prepare_job(config: Config, targets: str, vary: Sequence[str], workers: Any = 0,
                scheduler: str | None = None, step: Any = 0.01, max_iterations: Any = 30,
                method: str = "full", rb_tolerance: Any = None) -> CalibrationJob:
    """Every check of ``cavityrom calibrate``, before any work.

    Parameters
    ----------
    config : Config
        The starting config.
    targets : str
        A targets CSV file, or ``"table2"`` (the paper's non-zero Table 2 entries).
    vary : sequence of str
        The config keys to fit, each ``KEY`` or ``KEY=lo:hi`` (``KEY[i]`` for one list item).
    workers : int or str
        Dask workers for the Jacobian, 0 to 4 x the cores (0: every solve in this process).
    scheduler : str, optional
        Address ``tcp://HOST:PORT`` of a running Dask scheduler.
    step : float or str
        Central-difference step as a fraction of each range, 1e-6 to 0.5.
    max_iterations : int or str
        Most Gauss-Newton iterations, 1 to :data:`MAX_ITERATIONS`.
    method : {"full", "reduced"}
        ``reduced``: every evaluation from a certified reduced-basis model of the bounds
        (geometry and material parameters only; :mod:`cavityrom.rb`), corrected onto the full
        model (:mod:`cavityrom.calibrate.reduced`).
    rb_tolerance : float or str, optional
        Relative frequency error of the reduced method, in (0, 0.1) (default 1e-6).

    Returns
    -------
    CalibrationJob
        The checked job, its config's supports cut to those of the targets.

    Raises
    ------
    InputError
        Naming the option (``--step``, ``--vary``, ...) that is out of range or inconsistent.
    """
    from ..rb import DEFAULT_TOLERANCE, check_tolerance
    from ..sweep.reduced import check_method
    from .parameters import check_box, parse_vary
    from .targets import check_targets, read_targets

    method = check_method(method)
    if method == "full" and rb_tolerance is not None:
        raise InputError("--rb-tolerance", "applies to --method reduced only")
    tolerance = check_tolerance(DEFAULT_TOLERANCE if rb_tolerance is None else rb_tolerance) \
        if method == "reduced" else None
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
    if method == "reduced":
        from ..rb.model import check_reduced_config, check_varied_key

        for p in params:
            check_varied_key(p.label)
        check_reduced_config(config)
    used = tuple(bc for bc in config.modes.supports if any(t.support == bc for t in ts))
    cfg = config.replace(modes=replace(config.modes, supports=used))
    if scheduler is not None:
        from ..sweep.engine import check_scheduler

        check_scheduler(scheduler)
    return CalibrationJob(cfg, tuple(ts), tuple(params), step_, iterations, workers_, scheduler,
                          "targets: " + targets, method, tolerance)


def run_job(job: CalibrationJob):
    """Run a prepared job: serially, or on Dask when ``workers`` or ``scheduler`` is given.

    Parameters
    ----------
    job : CalibrationJob
        From :func:`prepare_job`.

    Returns
    -------
    CalibrationResult
        The fit (:func:`cavityrom.calibrate.calibrate`).
    """
    from .driver import calibrate
    from .model import DaskEvaluator

    kw = dict(step=job.step, max_iterations=job.max_iterations)
    if job.method == "reduced":
        from ..rb import build_reduced_model
        from .reduced import calibrate_reduced

        model = build_reduced_model(job.config, job.parameters, job.rb_tolerance)
        return calibrate_reduced(job.config, job.targets, job.parameters, model, **kw)
    if job.workers or job.scheduler:
        with DaskEvaluator.connect(job.workers or None, job.scheduler) as ev:
            return calibrate(job.config, job.targets, job.parameters, evaluator=ev, **kw)
    return calibrate(job.config, job.targets, job.parameters, **kw)
