"""``cavityrom table2``: the computed modes against the paper's Table 2 and the measured lines.

argparse -> :func:`cavityrom.compare.table2` -> :func:`cavityrom.compare.save_outputs`. Without
``--modes`` the listing (all four supports, n = 0, 1, and n = 2 if it reaches below the top of
the table, up to 10 % above the table's largest entry) is solved on the configured cavity; with
``--modes DIR`` the modes of a ``cavityrom modes`` run are reused (solved further on their own
mesh where they stop short). Writes into ``--out``:

``table2.csv``, ``table2.md``, ``table2.json``, ``listing.csv``, ``lines.csv``,
``sensitivity.csv``, ``table2.png``, ``lines.png``, ``summary.md``.

Example
-------
``cavityrom table2 --out out/table2`` (built-in TESLA cavity);
``cavityrom table2 --set mesh.size_mm=3 --no-sensitivity --out /tmp/t2`` (quick look).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import Config
from ..errors import InputError
from ..outdir import check_out_dir, output_lock
from ..paper import table2_max_hz
from .stage import check_same_model, save_outputs, table2, validate_options

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom table2`` (common ones are added by :mod:`cavityrom.cli`)."""
    parser.add_argument("--fmax-hz", type=float, default=None,
                        help=f"upper end of the listing (default: 1.1 x {table2_max_hz()} Hz, "
                             "the table's largest entry)")
    parser.add_argument("--modes", metavar="DIR", default=None,
                        help="reuse the modes (modes.json, modes.npz, mesh.msh) of a "
                             "`cavityrom modes` run instead of solving again")
    parser.add_argument("--no-sensitivity", action="store_true",
                        help="skip the sensitivity table (it costs 8 extra FE solves)")
    parser.add_argument("--sensitivity-step", type=float, default=0.05,
                        help="relative step h in ln p of the central differences (default 0.05)")
    parser.add_argument("--sensitivity-size-mm", type=float, default=None,
                        help="mesh size of the sensitivity re-solves (default: 3 x mesh.size_mm; "
                             "the log-derivatives barely depend on it)")


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """``cavityrom table2``: validate, build or read the modes, compare, write."""
    from ..fem import load_modes, operators
    from ..geometry import build

    out = check_out_dir(out)
    validate_options(config.modes.supports, args.fmax_hz, args.sensitivity_step,
                     args.sensitivity_size_mm)
    if args.modes is not None:
        if not (Path(args.modes) / "modes.json").is_file():
            raise InputError("--modes", f"no modes.json in {args.modes}")
        modes = load_modes(args.modes)
        check_same_model(modes, config, "--modes")
    else:
        modes = operators(build(config), config)
    cmp = table2(modes, fmax_hz=args.fmax_hz, sensitivity=not args.no_sensitivity,
                 sensitivity_step=args.sensitivity_step,
                 sensitivity_size_mm=args.sensitivity_size_mm)
    with output_lock(out):
        save_outputs(cmp, out)
