"""``cavityrom rf``: the accelerating (π) mode of the configured cavity and its figures of merit.

Builds the geometry, meshes the vacuum under its inner contour, solves the TM0 passband (H_phi,
P2) with the configured end closure and the π mode with the other one, and writes into
``--out``: ``rf.json`` (schema ``cavityrom.rf/1``), ``fields.npz`` (mesh and H_phi of the π mode
at Eacc = 1 MV/m, for the detuning stage), ``fields.vtu``, ``field_map.png``,
``axis_field.png``, ``surface_fields.png``, ``dispersion.png`` and ``summary.md``.

With ``--tune`` the equator radius (and, for flatness, the end half-cell lengths) are tuned to
``rf.target_frequency_hz`` first; ``tuning.json`` and ``tuned.toml`` (the whole configuration
with the tuned geometry, usable as ``--config``) are written too, and the outputs above describe
the tuned cavity.

Examples
--------
``cavityrom rf --out out/rf --set rf.end_closure=magnetic``
``cavityrom rf --tune --out out/rf_tuned``
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path

from .._io import write_json
from ..config import Config
from ..geometry import build_geometry
from ..outdir import check_out_dir, output_lock
from .analysis import analyse_rf
from .result import RFResult
from .stage import save_outputs

__all__ = ["add_arguments", "run"]

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom rf`` (the common ones come from :mod:`cavityrom.cli`)."""
    parser.add_argument("--tune", action="store_true",
                        help="tune Req (and the end-cell lengths for flatness) to rf.target_frequency_hz first")
    parser.add_argument("--min-flatness", type=float, default=None, metavar="F",
                        help="field flatness the tuning must reach (default 0.95; with --tune only)")
    parser.add_argument("--tuned-config", default=None, metavar="FILE",
                        help="also write the tuned configuration to FILE (always: OUT/tuned.toml; with --tune only)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.epilog = ("mesh and closure: --set rf.mesh_size_mm=4 --set rf.wall_mesh_size_mm=1 "
                     "--set rf.end_closure=magnetic")


def run(args: argparse.Namespace, config: Config, out: Path) -> RFResult:
    """Solve (optionally tune first) and write the rf stage's files into ``out``."""
    out = check_out_dir(out)
    config.rf.validate("rf")
    geom = build_geometry(config.geometry)   # validation first: nothing is written on bad input
    tuned = None
    if getattr(args, "tune", False):
        from .tuning import check_converged, check_tune_options, tune_equator

        flatness = check_tune_options(True, getattr(args, "min_flatness", None))
        tuned = check_converged(tune_equator(config, min_flatness=flatness),
                                config.rf.target_frequency_hz, flatness)
        config = dataclasses.replace(config, geometry=tuned.geometry)
        geom = build_geometry(config.geometry)
    result = analyse_rf(geom, config.rf)
    with output_lock(out):
        save_outputs(result, out, figures=not getattr(args, "no_figures", False))
        if tuned is not None:
            _write_tuning(out, config, tuned, getattr(args, "tuned_config", None))
    return result


def _write_tuning(out: Path, config: Config, tuned, extra: str | None) -> None:
    from .tuning import write_tuned_config

    write_json(out / "tuning.json", tuned.to_dict())
    write_tuned_config(out / "tuned.toml", config, tuned)
    if extra:
        write_tuned_config(extra, config, tuned)

