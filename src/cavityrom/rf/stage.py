"""The rf stage: the accelerating pi mode of the geometry stage's inner contour, its files and
report section."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from .._io import write_text
from ..report import Figure, Section
from ..stage import Stage
from .analysis import analyse_rf
from .figures import write_figures
from .result import RFResult
from .summary import FIGURE_CAPTIONS, summary_markdown

__all__ = ["analyse", "save_outputs", "STAGE"]

logger = logging.getLogger(__name__)


def analyse(cavity: Any, config: Any) -> RFResult:
    """TM010 passband, pi mode and figures of merit of ``cavity``'s inner contour.

    Parameters
    ----------
    cavity : Cavity or CavityGeometry
        From :func:`cavityrom.geometry.build` (its ``geometry``) or the profile itself.
    config : Config or ConfigPart
        Reads ``rf``.

    Returns
    -------
    RFResult
    """
    geom = getattr(cavity, "geometry", cavity)
    return analyse_rf(geom, config.rf)


def save_outputs(result: RFResult, folder: str | Path, figures: bool = True) -> list[Path]:
    """``rf.json``, ``fields.npz``, ``fields.vtu``, the four figures and ``summary.md``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [result.save(folder), folder / "fields.npz", folder / "fields.vtu"]
    if figures:
        paths += write_figures(result, folder)
    paths.append(write_text(folder / "summary.md", summary_markdown(result)))
    logger.info("rf: pi mode %.6f MHz, R/Q %.1f Ohm -> %s", result.pi_mode_frequency_hz / 1e6,
                result.r_over_q_ohm, folder)
    return paths


def _report(result: RFResult, folder: Path) -> list[Section]:
    return [Section("Accelerating mode (RF pi mode of the same contour)",
                    summary_markdown(result, heading=False),
                    [Figure(folder / name, caption) for caption, name in FIGURE_CAPTIONS])]


def _check(part) -> None:
    part.rf.validate("rf")


STAGE = Stage(name="rf", title="Accelerating mode", reads=("rf",), upstream=("geometry",),
              compute=lambda inputs, part: analyse(inputs["geometry"], part), save=save_outputs,
              load=lambda folder, inputs: RFResult.load(folder), report=_report, check=_check,
              beside=True)
