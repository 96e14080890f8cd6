"""``cavityrom config``: the config's JSON Schema, or the effective config and its sources.

Takes no ``--out`` and writes no file; prints to stdout.

Examples
--------
``cavityrom config --schema > cavityrom.schema.json`` (an editor then validates TOML files)
``cavityrom config --show --config my.toml --set mesh.size_mm=2`` (each key: default, file or --set)
``cavityrom config --show --json``
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .config import Config, effective_config
from .config_schema import config_toml, json_schema
from .errors import InputError

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom config`` (the common ones come from cli.py)."""
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--schema", action="store_true",
                      help="print the JSON Schema (draft 2020-12) of a config TOML file")
    what.add_argument("--show", action="store_true",
                      help="print the effective config (--config, --set applied), each key with "
                           "where its value came from: default, file or --set")
    parser.add_argument("--json", action="store_true",
                        help="with --show: JSON {config, sources} instead of annotated TOML")


def run(args: argparse.Namespace, config: Config, out: Path | None) -> None:
    """Print the schema or the effective config to stdout (``out`` is None: no files)."""
    if args.json and not args.show:
        raise InputError("--json", "applies to --show only (--schema is always JSON)")
    if args.schema:
        text = json.dumps(json_schema(), indent=2, allow_nan=False)
    else:
        config, sources = effective_config(args.config, args.set)
        if args.json:
            text = json.dumps({"config": config.to_dict(), "file": args.config, "sources": sources},
                              indent=2, allow_nan=False)
        else:
            head = f"# effective config: defaults, file {args.config}" if args.config else \
                "# effective config: defaults"
            text = head + (", --set" if args.set else "") + "\n" + config_toml(config, sources)
    sys.stdout.write(text.rstrip("\n") + "\n")
