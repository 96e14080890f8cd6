"""``cavityrom run``: argparse -> :func:`cavityrom.pipeline.run_pipeline`.

Examples
--------
``cavityrom run --out results`` (built-in TESLA cavity); ``--force`` recomputes every stage.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .config import Config

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", action="store_true", help="recompute every stage")


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    from .pipeline import run_pipeline

    run_pipeline(config, out, force=args.force)
