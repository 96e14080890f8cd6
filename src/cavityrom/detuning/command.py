"""``cavityrom detuning``: tuning sensitivity, stiffness, K_L, df/dp and per-mode detuning.

Takes the modes and the π mode from earlier stage folders (``--modes DIR``, ``--rf DIR``) or
computes them from the configuration, and writes into ``--out``: ``detuning.json`` (schema
``cavityrom.detuning/1``), ``slater.npz``, ``wall_pressure.png``, ``lorentz_vs_end_stiffness.png``,
``mode_detuning.png``, ``slater_check.png`` and ``summary.md``. The Slater check sweeps the peak
wall displacement over ``--amplitudes`` (default 1e-6 ... 1e-3 m).

Examples
--------
``cavityrom detuning --modes out/modes --rf out/rf --out out/detuning``
``cavityrom detuning --set supports.end_spring=true --set supports.end_spring_n_per_m=2e7``
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from ..config import Config
from ..errors import InputError
from ..outdir import check_out_dir, output_lock
from .analysis import DetuningResult
from .resolve import DEFAULT_AMPLITUDES_M, MAX_AMPLITUDES, check_amplitudes
from .stage import analyse, end_spring, save_outputs

__all__ = ["add_arguments", "check_options", "run"]

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom detuning`` (the common ones come from :mod:`cavityrom.cli`)."""
    parser.add_argument("--modes", metavar="DIR", default=None,
                        help="a modes stage folder (default: solve the modes of the config)")
    parser.add_argument("--rf", metavar="DIR", default=None,
                        help="an rf stage folder with rf.json and fields.npz (default: solve the pi mode)")
    parser.add_argument("--amplitudes", metavar="A,B,...", default=",".join(f"{a:g}" for a in DEFAULT_AMPLITUDES_M),
                        help="peak wall displacements (m) of the Slater re-solve check, at most 12 (default %(default)s)")
    parser.add_argument("--no-check", action="store_true", help="skip the Slater re-solve check")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def _amplitudes(text: str) -> tuple[float, ...]:
    items = [v for v in text.split(",") if v.strip()]
    if len(items) > MAX_AMPLITUDES:  # refused before the values are read
        return check_amplitudes(items)
    try:
        values = tuple(float(v) for v in items)
    except ValueError:
        raise InputError("--amplitudes", f"must be numbers separated by commas, got {text[:80]!r}") from None
    return check_amplitudes(values)


def check_options(config: Config, options: dict) -> None:
    """Every check of ``cavityrom detuning`` that can fail before work (:mod:`cavityrom.preflight`):
    the end spring and ``--amplitudes`` (the folders: :func:`cavityrom.detuning.checks.check_upstream`)."""
    end_spring(config)
    _amplitudes(options.get("amplitudes") or ",".join(map(str, DEFAULT_AMPLITUDES_M)))


def run(args: argparse.Namespace, config: Config, out: Path) -> DetuningResult:
    """Compute (or load) the modes and the π mode, then the detuning figures into ``out``."""
    from .. import fem, geometry, rf

    out = check_out_dir(out)
    end_spring(config)                              # bad input before any work
    amplitudes = _amplitudes(getattr(args, "amplitudes", ",".join(map(str, DEFAULT_AMPLITUDES_M))))
    rf_result = None
    if getattr(args, "rf", None):
        from ..rf.checks import check_rf_folder

        rf_result = check_rf_folder(args.rf, geometry.build_geometry(config.geometry))
    if getattr(args, "modes", None):
        modal = fem.load_modes(args.modes)
    else:
        modal = fem.solve(geometry.build(config), config)
    if rf_result is None:
        rf_result = rf.analyse(modal.cavity, config)
    result = analyse(modal, rf_result, config, slater_check=not getattr(args, "no_check", False),
                     amplitudes=amplitudes, central=True)
    with output_lock(out):
        save_outputs(result, out, figures=not getattr(args, "no_figures", False))
    return result
