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
    from .cli import add_graph_arguments

    add_graph_arguments(parser)


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    from .cli import graph_cache
    from .pipeline import run_pipeline

    run_pipeline(config, out, force=args.force, cache=graph_cache(args))
