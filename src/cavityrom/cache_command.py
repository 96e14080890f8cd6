"""``cavityrom cache info | clear``: the shared stage cache (:mod:`cavityrom.cache`).

Examples
--------
``cavityrom cache info`` prints the root, the entries per stage and the size as JSON;
``cavityrom cache clear`` removes every entry.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .config import Config

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("info", "clear"), help="info: what the cache holds; "
                        "clear: remove every entry")
    parser.add_argument("--cache", metavar="DIR", default=None,
                        help="stage cache folder (default: $CAVITYROM_CACHE or the user's cache folder)")


def run(args: argparse.Namespace, config: Config, out: Path | None) -> None:
    from .cache import Cache

    cache = (Cache(args.cache) if args.cache else Cache.default()).check(
        "--cache" if args.cache else "CAVITYROM_CACHE")
    if args.action == "info":
        sys.stdout.write(json.dumps(cache.info(), indent=2) + "\n")
    else:
        n = cache.clear()
        sys.stdout.write(f"removed {n} entries from {cache.root}\n")
