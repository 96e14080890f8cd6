"""``cavityrom calibrate --method reduced``: the fit on a reduced-basis model, corrected onto the
full model (issue 22).

The reduced model (:func:`cavityrom.rb.build_reduced_model`) lives on the centre's mesh moved
onto each sample; the full method's residuals are fresh meshes of each sample, what ``cavityrom
modes`` computes. The two differ by the discretisation (a few 1e-5 in frequency on the TESLA
mesh), which a fit on the moved mesh turns into a few 1e-3 of the wall thickness. So the fit is
corrected by *output space mapping* (Bandler et al. 2004; Koziel et al. 2006): at the fitted
point x*, one fresh-mesh solve gives each mode's ratio

    c_k = f_full,k(x*) / f_reduced,k(x*),

the reduced model times c is fitted again from x*, and so on until x* moves by less than the
fit's tolerance. At the end the corrected model equals the full model at x*, and its Jacobian is
the reduced model's (the full method's is a difference quotient on moved meshes too), so the
fixed point is the full method's solution up to that Jacobian's difference times the residual:
exact for consistent (synthetic) targets.

Each correction costs one fresh-mesh solve (a ``modes`` call); the fits themselves cost
reduced solves only.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time
from collections.abc import Sequence
from typing import Any

from ..config import Config
from .driver import DEFAULT_MAX_ITERATIONS, DEFAULT_STEP, DEFAULT_TOL, CalibrationResult, calibrate
from .model import ReducedEvaluator, SerialEvaluator
from .parameters import Parameter, apply_values
from .targets import Target

__all__ = ["calibrate_reduced", "CorrectedEvaluator", "MAX_CORRECTIONS", "FIT_TOL"]

logger = logging.getLogger(__name__)

#: most output-space-mapping corrections (fresh-mesh solves) after the first reduced fit
MAX_CORRECTIONS = 4
#: ftol = xtol = gtol of the fits on the reduced model: its evaluations cost milliseconds, so
#: each fit runs to the float64 floor of the log residuals rather than stopping where a full
#: solve would (a gradient of 1e-6 leaves the parameters about 1e-5 from the optimum)
FIT_TOL = 1e-12


def _key(support: str, entry: tuple) -> tuple:
    """A mode of a listing entry (frequency, family, harmonic, index, copy), frequency left out."""
    return (support,) + tuple(entry[1:])


class CorrectedEvaluator(ReducedEvaluator):
    """:class:`~cavityrom.calibrate.model.ReducedEvaluator` with every mode's frequency times its
    correction ratio (1 for a mode without one)."""

    def __init__(self, model: Any):
        super().__init__(model)
        #: (support, family, harmonic, index, copy) -> f_full / f_reduced at the last x*
        self.ratio: dict[tuple, float] = {}

    def map(self, configs: Sequence[dict], supports: Sequence[str],
            reference: dict | None = None) -> list[dict]:
        out = super().map(configs, supports, reference)
        return [{bc: [(e[0] * self.ratio.get(_key(bc, e), 1.0),) + tuple(e[1:]) for e in entries]
                 for bc, entries in listing.items()} for listing in out]

    def correct(self, full: dict, reduced: dict) -> float:
        """Set the ratios from the full and the (uncorrected) reduced listings of one config;
        returns the largest |ratio − 1|."""
        fr = {_key(bc, e): e[0] for bc, entries in reduced.items() for e in entries}
        self.ratio = {k: e[0] / fr[k] for bc, entries in full.items() for e in entries
                      if (k := _key(bc, e)) in fr and fr[k] > 0}
        return max((abs(r - 1.0) for r in self.ratio.values()), default=0.0)


def calibrate_reduced(config: Config, targets: Sequence[Target], parameters: Sequence[Parameter],
                      model: Any, step: float = DEFAULT_STEP,
                      max_iterations: int = DEFAULT_MAX_ITERATIONS, tol: float = DEFAULT_TOL,
                      corrections: int = MAX_CORRECTIONS) -> CalibrationResult:
    """Fit ``parameters`` to ``targets`` on the reduced ``model``, corrected onto the full model
    (module docstring).

    Parameters
    ----------
    config, targets, parameters, step, max_iterations, tol
        As :func:`cavityrom.calibrate.calibrate`.
    model : ReducedModel
        Of the box of ``parameters`` (:func:`cavityrom.rb.build_reduced_model`).
    corrections : int
        At most this many corrections (one fresh-mesh solve each); they stop when the fit
        moves by at most ``tol`` of each range.

    Returns
    -------
    CalibrationResult
        The last fit, its ``start`` the first fit's, ``iterations`` of every fit, ``elapsed_s``
        the whole, and ``work`` with the fresh-mesh solves (``meshes``, ``solves``) and
        ``corrections`` (the fits after the first), ``correction_max`` (the largest
        |f_full/f_reduced − 1| of the last correction) and ``offline_s`` (the model's offline
        phase, not in ``elapsed_s``).
    """
    t0 = time.perf_counter()
    parameters = list(parameters)
    supports = list(dict.fromkeys(t.support for t in targets))
    evaluator = CorrectedEvaluator(model)
    fresh = SerialEvaluator()
    kw = dict(step=step, max_iterations=max_iterations, tol=min(tol, FIT_TOL))
    first = result = calibrate(config, targets, parameters, evaluator=evaluator, **kw)
    iterations = list(result.iterations)
    nfev, njev = result.nfev, result.njev
    done, largest = 0, 0.0
    for done in range(1, corrections + 1):
        data = apply_values(config, parameters, result.values)
        (full,) = fresh.map([copy.deepcopy(data)], supports)
        (reduced,) = ReducedEvaluator.map(evaluator, [data], supports)  # uncorrected
        largest = evaluator.correct(full, reduced)
        start = [dataclasses.replace(p, start=v) for p, v in zip(parameters, result.values)]
        new = calibrate(config, targets, start, evaluator=evaluator, **kw)
        iterations += new.iterations
        nfev, njev = nfev + new.nfev, njev + new.njev
        moved = max(abs(p.scaled(a) - p.scaled(b)) for p, a, b in zip(parameters, new.values,
                                                                        result.values))
        logger.info("calibrate: correction %d onto the full model (largest |f_full/f_reduced - 1| "
                    "= %.2e): the fit moved %.2e of a range", done, largest, moved)
        result = new
        if moved <= tol:
            break
    else:
        logger.warning("calibrate: %d corrections and the fit still moves; reported as it stands",
                       corrections)
    work = dict(evaluator.work)
    for k in ("evaluations", "meshes", "solves"):
        work[k] = work.get(k, 0) + fresh.work[k]
    work.update(corrections=done, correction_max=float(largest), offline_s=float(model.offline_s))
    return dataclasses.replace(
        result, start=first.start, model_before_hz=first.model_before_hz,
        residuals_before=first.residuals_before, assignment_before=first.assignment_before,
        iterations=[dict(it, iteration=i + 1) for i, it in enumerate(iterations)],
        nfev=nfev, njev=njev, work=work, elapsed_s=time.perf_counter() - t0,
        config=config)
