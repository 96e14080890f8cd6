"""``cavityrom control``: design, analyse and simulate the observer-based Lyapunov controller.

Usage::

    cavityrom control --rom rom.json [--full-rom full_rom.json] --out DIR
    cavityrom control --bc mid-fixed [--config F] --out DIR     # builds both ROMs from the FE model

With ``--rom`` the ROM comes from a file (from ``cavityrom rom`` or written by hand); the spillover
check needs ``--full-rom`` then. With ``--bc`` the design ROM (``rom.modes``/``rom.fmax_hz``) and
the full ROM (all longitudinal modes up to ``control.spillover_fmax_hz``, no static correction)
are built from the config through geometry -> fem -> rom. Everything is validated before ``DIR``
is created.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import Config
from ..errors import InputError
from ..outdir import check_out_dir, output_lock
from ..supports import ACTUATED_SUPPORTS
from ..rom.model import ModalROM

__all__ = ["add_arguments", "run", "roms_from_config"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group()
    src.add_argument("--rom", metavar="FILE", help="design ROM (rom.json)")
    src.add_argument("--bc", metavar="NAME", help=f"build the ROMs from the config for this support "
                     f"({', '.join(ACTUATED_SUPPORTS)}); default when --rom is absent: rom.bc")
    parser.add_argument("--full-rom", metavar="FILE", help="larger ROM for the spillover check (rom.json)")
    parser.add_argument("--gamma", type=float, metavar="G",
                        help="velocity feedback gain, N s/m (> 0); default: control.gamma or automatic")
    parser.add_argument("--no-spillover", action="store_true",
                        help="with --bc: skip building the full model and the spillover check")


def roms_from_config(config: Config, bc: str, full: bool = True) -> tuple[ModalROM, ModalROM | None]:
    """Design ROM and full (spillover) ROM of ``bc`` through geometry -> fem operators -> rom."""
    from ..fem import operators
    from ..geometry import build
    from ..rom import reduce, spillover_model

    modes = operators(build(config), config)
    design_rom = reduce(modes, config, bc=bc)
    return design_rom, spillover_model(modes, config, bc) if full else None


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    from .lyapunov import check_gamma
    from .stage import design

    out = check_out_dir(out)
    gamma = None if args.gamma is None else check_gamma(args.gamma, "--gamma")
    for option, value in (("--rom", args.rom), ("--full-rom", args.full_rom)):
        if value is not None and not Path(value).is_file():
            raise InputError(option, f"no such file: {value}")
    if args.rom is not None:
        rom = ModalROM.load(args.rom)
        full = ModalROM.load(args.full_rom) if args.full_rom else None
    else:
        bc = args.bc or config.rom.bc
        if bc not in ACTUATED_SUPPORTS:
            raise InputError("--bc", f"must be one of {', '.join(ACTUATED_SUPPORTS)}, got {bc!r}")
        if args.full_rom:
            full = ModalROM.load(args.full_rom)
            rom, _ = roms_from_config(config, bc, full=False)
        else:
            rom, full = roms_from_config(config, bc, full=not args.no_spillover)
    if full is not None and full.bc != rom.bc:
        raise InputError("--full-rom", f"support {full.bc!r} differs from the design ROM's {rom.bc!r}")
    study = design(rom, config, full, gamma=gamma)   # validates before writing
    with output_lock(out):
        study.save(out)
