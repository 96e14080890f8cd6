"""``cavityrom rom``: the ROM of the longitudinal modes, checked against the full FE response.

Writes into ``--out``: ``rom.json`` (schema ``cavityrom.rom/1``), ``rom.mat`` (MATLAB),
``rom_rod.json`` (the paper's uniform rod, c_eff fitted to the first FE longitudinal mode),
``check.json`` / ``check.csv`` (ROM vs direct FE harmonic response), ``rod_table.csv`` (rod vs FE
frequencies), ``effective_mass.csv`` (fixed-free), ``bode.png``, ``couplings.png`` and
``summary.md``.

Examples
--------
``cavityrom rom --bc mid-fixed --modes 3 --out out/rom``
``cavityrom rom --bc fixed-free --fmax 1000 --normalisation sensor --out out/rom-ff``
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import Config
from ..outdir import check_out_dir, output_lock
from ..supports import ACTUATED_SUPPORTS
from .build import KEEP_CHOICES
from .options import check_rom_options

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom rom`` (the common ones come from cli.py)."""
    parser.add_argument("--bc", metavar="NAME", help=f"support ({', '.join(ACTUATED_SUPPORTS)}; "
                        "default: rom.bc of the config)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--modes", type=int, metavar="K", help="keep K longitudinal modes (default: rom.modes)")
    group.add_argument("--fmax", type=float, metavar="HZ", help="keep the longitudinal modes up to HZ")
    parser.add_argument("--normalisation", choices=("mass", "sensor"),
                        help="mass (M = I) or sensor (c = [1 ... 1], eq. 30); default: rom.normalisation")
    parser.add_argument("--keep", choices=KEEP_CHOICES,
                        help="which longitudinal modes: all, driven, observed or driven-observed "
                        "(default: rom.keep)")
    parser.add_argument("--no-static-correction", action="store_true",
                        help="no residual-flexibility feedthrough")
    parser.add_argument("--check-frequencies", type=int, default=200, metavar="N",
                        help="frequencies of the ROM vs full FE check (>= 200 recommended; 0 = skip; "
                        "default: %(default)s)")


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """Build, check and write the ROM (validates every option before writing anything)."""
    from ..fem import operators
    from ..geometry import build
    from .reduction import analyse, rom_options

    out = check_out_dir(out)
    check_rom_options(vars(args))
    options = dict(modes=args.modes, fmax_hz=args.fmax, normalisation=args.normalisation,
                   keep=args.keep, static_correction=False if args.no_static_correction else None)
    rom_options(config.rom, args.bc, parameter="--bc", **options)  # validated before any work
    modes = operators(build(config), config)
    analysis = analyse(modes, config, bc=args.bc, check_frequencies=args.check_frequencies,
                       **options)
    with output_lock(out):
        analysis.save(out)
