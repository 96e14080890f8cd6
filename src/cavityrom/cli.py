"""The ``cavityrom`` command: ``geometry | modes | table2 | rom | control | run``.

Each sub-command lives in its stage (``cavityrom.<stage>.command``), which provides
``add_arguments(parser)`` for its own options and ``run(args, config, out)`` for the work.
Bad input exits with code 2 and one line that names the parameter; nothing is written then.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from pathlib import Path

from .errors import InputError, SolverError

__all__ = ["main", "COMMANDS"]

#: sub-command -> (module that implements it, one-line help)
COMMANDS = {
    "geometry": ("cavityrom.geometry.command", "build the cavity profile and its Gmsh mesh"),
    "modes": ("cavityrom.fem.command", "Fourier-harmonic axisymmetric modal analysis"),
    "table2": ("cavityrom.compare.command", "compare the modes with the paper's Table 2 and the measured lines"),
    "rf": ("cavityrom.rf.command", "accelerating pi mode of the same contour and its RF figures of merit"),
    "detuning": ("cavityrom.detuning.command", "detuning of the pi mode: df/dL, stiffness, K_L, df/dp, per-mode Hz"),
    "rom": ("cavityrom.rom.command", "reduced-order model of the longitudinal modes"),
    "control": ("cavityrom.control.command", "observer-based Lyapunov controller and closed loop"),
    "sweep": ("cavityrom.sweep.command", "grid or Monte Carlo study of config keys on Dask"),
    "calibrate": ("cavityrom.calibrate.command", "fit config keys to measured frequencies (FE model updating)"),
    "config": ("cavityrom.config_command", "print the config's JSON Schema, or the effective config and where each value came from"),
    "run": ("cavityrom.command", "the whole job: geometry -> modes -> table2 -> rf -> detuning -> rom -> control -> report"),
}


def _parser(command: str | None) -> tuple[argparse.ArgumentParser, object]:
    """The argument parser; only the chosen command's module is imported (keeps --help fast)."""
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="cavityrom",
        description="Mechanical modes, reduced-order model and vibration control of SRF cavities.",
        epilog="Each command takes --config FILE, --out DIR and --set KEY=VALUE; see COMMAND --help.",
    )
    parser.add_argument("--version", action="version", version=f"cavityrom {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    module = None
    for name, (modname, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        p.add_argument("--config", metavar="FILE", help="TOML file (default: built-in TESLA cavity)")
        p.add_argument("--out", metavar="DIR", default=f"out/{name}", help="output folder (default: %(default)s)")
        p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                       help="override a config key, e.g. geometry.wall_thickness_mm=3.0 (repeatable)")
        p.add_argument("--quiet", action="store_true", help="no progress messages")
        if name == command:
            module = importlib.import_module(modname)
            module.add_arguments(p)
    return parser, module


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cavityrom`` console script; returns the exit code."""
    from ._progress import install_cli_handler
    from .config import load_config

    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser, module = _parser(command if command in COMMANDS else None)
    args = parser.parse_args(argv)
    handler = install_cli_handler(args.quiet)
    try:
        config = load_config(args.config, args.set)
        # issue 11: every check that can fail (output folder, input files, resource budget,
        # geometry) before the command's first progress line or file
        from .preflight import preflight
        if getattr(module, "PREFLIGHT", True):
            preflight(args.command, config, vars(args))
        module.run(args, config, Path(args.out))
    except InputError as exc:
        print(f"cavityrom {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"cavityrom {args.command}: solver error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # e.g. --out on a read-only disk: one line, no traceback
        print(f"cavityrom {args.command}: cannot write or read a file: {exc}", file=sys.stderr)
        return 1
    finally:
        logging.getLogger("cavityrom").removeHandler(handler)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
