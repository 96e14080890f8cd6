"""``cavityrom calibrate``: fit config keys to measured or reference frequencies.

Examples
--------
``cavityrom calibrate --targets table2 --vary geometry.wall_thickness_mm --vary material.youngs_modulus_gpa --out out/calibrate``

``cavityrom calibrate --targets tap_test.csv --vary geometry.end_mass_kg=0:3 --workers 2 --out out/cal``
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from .._progress import quiet_solves
from ..config import Config
from .job import prepare_job, run_job

__all__ = ["add_arguments", "run"]

logger = logging.getLogger(__name__)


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
    parser.add_argument("--method", default="full", metavar="full|reduced",
                        help="full (default): FE solves; reduced: a certified reduced-basis model "
                             "of the bounds (geometry and material keys), corrected onto the full "
                             "model by a fresh-mesh solve at each fitted point")
    parser.add_argument("--rb-tolerance", default=None, metavar="TOL",
                        help="relative frequency error of --method reduced, in (0, 0.1) "
                             "(default 1e-6)")


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """Check everything, fit, then write calibration.json, calibrated.toml, targets.png, summary.md."""
    from ..graph import check, plan
    from ..outdir import check_out_dir, output_lock
    from .report import save_outputs

    out = check_out_dir(out)
    check(plan(config, "modes"), label="calibrate")   # each evaluation: a modes-sized job
    job = prepare_job(config, args.targets, args.vary, args.workers, args.scheduler, args.step,
                      args.max_iterations, args.method, args.rb_tolerance)
    logger.info("calibrate: %d targets, %d parameters (%s)%s", len(job.targets),
                len(job.parameters), ", ".join(p.label for p in job.parameters),
                f", Jacobian on {job.workers or 'the scheduler'} Dask workers"
                if job.workers or job.scheduler else "")
    with output_lock(out):
        with quiet_solves():
            result = run_job(job)
        # calibrated.toml keeps the user's supports: the fit only computed the targets' ones
        result.config = config
        save_outputs(result, out, source=job.source)
    logger.info("calibration written to %s", out)
