"""The ``cavityrom`` command, built from the stage registry.

Every stage with a command (:attr:`Stage.command`) is a sub-command whose options are the stage's
declared options (:class:`~cavityrom.stage.Option`); it runs through the stage graph
(:func:`cavityrom.graph.run_command`): its upstream stages are computed or reused from the shared
cache, then its own files are written into ``--out``. ``run`` runs every stage and writes the
report; ``sweep``, ``calibrate``, ``cache`` and ``config`` are commands of their own modules
(``add_arguments(parser)`` and ``run(args, config, out)``). Bad input exits with code 2 and one
line that names the parameter; nothing is written then.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from pathlib import Path

from .errors import InputError, SolverError

__all__ = ["main", "COMMANDS", "stage_commands", "stage_options"]

#: commands that are not one stage: sub-command -> (module, one-line help)
COMMANDS = {
    "run": ("cavityrom.command", "the whole job: every stage, then the report"),
    "sweep": ("cavityrom.sweep.command", "grid or Monte Carlo study of config keys on Dask"),
    "calibrate": ("cavityrom.calibrate.command", "fit config keys to measured frequencies (FE model updating)"),
    "cache": ("cavityrom.cache_command", "show or clear the shared stage cache"),
    "config": ("cavityrom.config_command", "print the config's JSON Schema, or the effective config and where each value came from"),
}

#: commands that take no --out (they write nothing but their answer)
NO_OUTPUT = {"cache", "config"}


def stage_commands() -> dict:
    """Sub-command -> stage, for every stage of the registry that has a command."""
    from .registry import STAGES

    return {st.command: st for st in STAGES if st.command}


def _add_stage_options(parser: argparse.ArgumentParser, stage) -> None:
    for opt in stage.options:
        if not opt.cli:
            continue
        kw: dict = {"help": opt.help, "dest": opt.name}
        if opt.is_switch:
            # a switch stores True when given; "--no-x" switches of a default-True stage
            # option store False
            kw["action"] = "store_false" if opt.cli_flag.startswith("--no-") and opt.default is True \
                else "store_true"
            kw["default"] = None
        else:
            if opt.type is not str:
                kw["type"] = opt.type
            if opt.repeat:
                kw["action"] = "append"
            if opt.metavar:
                kw["metavar"] = opt.metavar
            if opt.choices:
                kw["choices"] = opt.choices
            kw["default"] = None
            if opt.default is not None and opt.is_stage_option:
                kw["help"] += f" (default: {opt.default if not isinstance(opt.default, tuple) else ','.join(map(str, opt.default))})"
        parser.add_argument(opt.cli_flag, **kw)


def stage_options(command: str, argv: list[str]) -> dict:
    """The options of ``cavityrom <command> argv...`` as :func:`cavityrom.graph.run_command`
    takes them (option name -> value, None when not given).

    Examples
    --------
    >>> stage_options("rom", ["--bc", "fixed-free", "--modes", "2"])["modes"]
    2
    """
    stage = stage_commands()[command]
    parser = argparse.ArgumentParser(prog=f"cavityrom {command}")
    _add_stage_options(parser, stage)
    args = parser.parse_args(argv)
    return {opt.name: getattr(args, opt.name) for opt in stage.options if opt.cli}


def add_graph_arguments(parser: argparse.ArgumentParser) -> None:
    """``--cache DIR``, ``--no-cache`` and ``--force`` of the commands that run the graph."""
    parser.add_argument("--cache", metavar="DIR", default=None,
                        help="stage cache folder (default: $CAVITYROM_CACHE or the user's cache folder)")
    parser.add_argument("--no-cache", action="store_true",
                        help="neither read nor write the shared stage cache")
    parser.add_argument("--force", action="store_true", help="recompute every stage")


def graph_cache(args: argparse.Namespace):
    """The cache the options choose (None with ``--no-cache``), checked before any work."""
    from .cache import Cache

    if getattr(args, "no_cache", False):
        if getattr(args, "cache", None):
            raise InputError("--no-cache", "and --cache exclude each other")
        return None
    cache = Cache(args.cache) if getattr(args, "cache", None) else Cache.default()
    return cache.check("--cache" if getattr(args, "cache", None) else "CAVITYROM_CACHE")


def _parser(command: str | None) -> tuple[argparse.ArgumentParser, object]:
    """The argument parser; only the chosen command's module is imported (keeps --help fast)."""
    from ._version import __version__

    parser = argparse.ArgumentParser(
        prog="cavityrom",
        description="Mechanical modes, reduced-order model and vibration control of SRF cavities.",
        epilog="Each command takes --config FILE, --out DIR and --set KEY=VALUE; see COMMAND --help.",
    )
    parser.add_argument("--version", action="version", version=f"cavityrom {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    module = None
    commands = {name: ("stage", st.help) for name, st in stage_commands().items()}
    commands.update({name: (modname, help_) for name, (modname, help_) in COMMANDS.items()})
    for name, (kind, help_) in commands.items():
        p = sub.add_parser(name, help=help_, description=help_)
        p.add_argument("--config", metavar="FILE", help="TOML file (default: built-in TESLA cavity)")
        if name not in NO_OUTPUT:
            p.add_argument("--out", metavar="DIR", default=f"out/{name}",
                           help="output folder (default: %(default)s)")
        p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                       help="override a config key, e.g. geometry.wall_thickness_mm=3.0 (repeatable)")
        p.add_argument("--quiet", action="store_true", help="no progress messages")
        if kind == "stage":
            _add_stage_options(p, stage_commands()[name])
            add_graph_arguments(p)
        elif name == command:
            module = importlib.import_module(kind)
            module.add_arguments(p)
    return parser, module


def _run_stage(args: argparse.Namespace, config, out: Path) -> None:
    from .graph import run_command
    from .outdir import check_out_dir

    stage = stage_commands()[args.command]
    out = check_out_dir(out)
    cache = graph_cache(args)
    options = {opt.name: getattr(args, opt.name) for opt in stage.options if opt.cli}
    run_command(stage.name, config, options, out, cache=cache, force=args.force)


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
        from .outdir import check_out_dir

        # the output folder first: a refusal leaves nothing and costs nothing
        out = check_out_dir(args.out) if hasattr(args, "out") else None
        if module is None:
            _run_stage(args, config, out)
        else:
            module.run(args, config, out)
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
