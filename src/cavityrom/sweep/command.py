"""``cavityrom sweep``: a grid or Monte Carlo study of any config keys, on Dask.

Examples
--------
``cavityrom sweep --vary geometry.wall_thickness_mm=2.6:3.0:5 --vary material.youngs_modulus_gpa=100,105,110 --out out/sweep``

``cavityrom sweep --sample geometry.wall_thickness_mm="normal(2.8,0.1)" --samples 200 --seed 1 --lhs --scheduler tcp://10.0.0.5:8786 --out out/mc``
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import Config
from ..errors import InputError

__all__ = ["add_arguments", "run", "spec_from_args"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom sweep`` (the common ones come from :mod:`cavityrom.cli`)."""
    from .outputs import DEFAULT_OUTPUTS, OUTPUTS

    parser.add_argument("--vary", action="append", default=[], metavar="KEY=start:stop:num|v1,v2,...",
                        help="grid key (repeatable; the Cartesian product of all)")
    parser.add_argument("--sample", action="append", default=[],
                        metavar="KEY=normal(mean,sd)|uniform(lo,hi)",
                        help="Monte Carlo key (repeatable, independent)")
    parser.add_argument("--samples", default=None, metavar="N", help="Monte Carlo sample count")
    parser.add_argument("--seed", default=None, metavar="S", help="random seed (default 0)")
    parser.add_argument("--lhs", action="store_true", help="Latin hypercube sampling")
    parser.add_argument("--spec", default=None, metavar="FILE",
                        help="TOML file with [vary] or [sample], samples, seed, latin_hypercube, outputs")
    parser.add_argument("--outputs", default=None, metavar="NAME,NAME",
                        help=f"default {','.join(DEFAULT_OUTPUTS)}; available: "
                             + "; ".join(f"{o.name}: {o.help}" for o in OUTPUTS.values()))
    parser.add_argument("--workers", default=None, metavar="N",
                        help="LocalCluster worker processes, one thread each (default: core count; at most 4 per core)")
    parser.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                        help="use a running Dask scheduler instead of a LocalCluster")
    parser.add_argument("--retries", default="2", metavar="N", help="reruns of a failing task")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--method", default="full", metavar="full|reduced",
                        help="full (default): a full FE solve per sample on its own mesh; "
                             "reduced: a certified reduced-basis model of the box, the nominal "
                             "mesh moved onto each sample (geometry and material keys only)")
    parser.add_argument("--rb-tolerance", default=None, metavar="TOL",
                        help="relative frequency error of --method reduced, in (0, 0.1) "
                             "(default 1e-6); a sample whose estimate exceeds it is solved in full")


def _int(value: str | None, parameter: str, minimum: int) -> int | None:
    if value is None:
        return None
    try:
        n = int(value)
    except (TypeError, ValueError):
        raise InputError(parameter, f"must be an integer >= {minimum}, got {value!r}") from None
    if n < minimum:
        raise InputError(parameter, f"must be an integer >= {minimum}, got {n}")
    return n


def spec_from_args(args: argparse.Namespace):
    """The :class:`~cavityrom.sweep.spec.SweepSpec` of the command line (and ``--spec``)."""
    from .spec import SweepSpec, parse_sample, parse_vary, spec_from_toml

    items: dict = {}
    if args.spec is not None:
        if args.vary or args.sample:
            raise InputError("--spec", "give the varied keys in the file or with --vary/--sample, "
                                       "not both")
        items = spec_from_toml(args.spec)
    else:
        items["axes"] = tuple(parse_vary(v) for v in args.vary)
        items["distributions"] = tuple(parse_sample(v) for v in args.sample)
    samples = _int(args.samples, "--samples", 1)
    if samples is not None:
        items["samples"] = samples
    seed = _int(args.seed, "--seed", 0)
    if seed is not None:
        items["seed"] = seed
    if args.lhs:
        items["latin_hypercube"] = True
    if args.outputs is not None:
        names = tuple(n.strip() for n in args.outputs.split(",") if n.strip())
        if not names:
            raise InputError("--outputs", "must name at least one output")
        items["outputs"] = names
    return SweepSpec(**items)


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """Parse the spec, then :func:`cavityrom.sweep.run_sweep`."""
    from .._progress import quiet_solves
    from ..graph import check, plan
    from ..outdir import check_out_dir
    from .study import run_sweep

    check_out_dir(out)
    check(plan(config, "modes"), label="sweep")   # the base point: a modes-sized job at most
    spec = spec_from_args(args)
    with quiet_solves():   # the offline full solves of a reduced study: one line per snapshot
        run_sweep(spec, config, out, workers=args.workers,
                  scheduler=args.scheduler, retries=_int(args.retries, "--retries", 0),
                  figures=not args.no_figures, method=args.method,
                  rb_tolerance=args.rb_tolerance)
