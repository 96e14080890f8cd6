"""``cavityrom geometry``: the cavity profile, its wall and the Gmsh mesh.

argparse -> :func:`cavityrom.geometry.build` -> :meth:`Cavity.save`: ``geometry.json`` (active
and total length, mass, wall angles, node and element counts, the geometry config), ``mesh.msh``
(Gmsh 2.2, named boundaries), ``mesh.vtu``, ``profile.png`` and ``summary.md``. Everything is
validated before ``--out`` is created.

Examples
--------
``cavityrom geometry --out out/geometry --set geometry.cells=0``
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import Config
from ..outdir import check_out_dir, output_lock
from .artifact import build

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options beyond the common ones: the mesh size is ``--set mesh.size_mm=...``."""
    parser.epilog = "mesh size: --set mesh.size_mm=1.4; plain tube: --set geometry.cells=0"


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """Build, mesh and export the cavity of ``config`` into ``out``."""
    out = check_out_dir(out)
    cavity = build(config)  # validates the geometry and the mesh size before any message
    with output_lock(out):
        cavity.save(out)
