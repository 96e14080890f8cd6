"""The rf stage: the accelerating pi mode of the geometry stage's inner contour, its files and
report section."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from .._io import write_text
from ..report import Figure, Section
from ..stage import Option, Stage, copy_stage_files
from .analysis import analyse_rf
from .figures import write_figures
from .result import RFResult
from .summary import FIGURE_CAPTIONS, summary_markdown
from .tuning import DEFAULT_MIN_FLATNESS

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




def _check(config, options) -> None:
    """A geometry the rf stage can solve, its vacuum mesh within bounds, and the ``--tune``
    options (given only with ``--tune``, a target within the tuning's reach)."""
    from ..geometry import build_geometry
    from .analysis import check_rf_inputs
    from .checks import check_options

    check_rf_inputs(build_geometry(config.geometry), config.rf)
    check_options(config, options)


def _compute(inputs, part, options) -> RFResult:
    geom = inputs["geometry"].geometry
    if not options.get("tune"):
        return analyse(geom, part)
    from ..geometry import build_geometry
    from .tuning import TuningInputs, check_converged, check_tune_options, tune_equator

    flat = check_tune_options(True, options.get("min_flatness"))
    tuned = check_converged(tune_equator(TuningInputs(rf=part.rf, geometry=geom.config),
                                         min_flatness=flat), part.rf.target_frequency_hz, flat)
    result = analyse(build_geometry(tuned.geometry), part)
    result.tuning = tuned
    return result


def _save(result: RFResult, folder: Path, options) -> list[Path]:
    from .._io import write_json
    from ..stage import section_dict

    paths = save_outputs(result, folder, figures=options.get("figures", True))
    tuned = result.tuning
    if tuned is not None:
        paths.append(write_json(folder / "tuning.json",
                                {**tuned.to_dict(), "geometry": section_dict(tuned.geometry)}))
    return paths


def _export(result: RFResult, folder: Path, out: Path, config, options) -> None:
    """The stage's files, and with ``--tune`` the whole config with the tuned geometry as
    ``tuned.toml`` (and ``--tuned-config FILE``)."""
    from .._io import read_json, write_text
    from ..config import config_from_dict
    from .tuning import config_toml

    copy_stage_files(folder, out)
    if not options.get("tune"):
        return
    tuning = read_json(folder / "tuning.json")
    data = {**config.to_dict(), "geometry": tuning["geometry"]}
    config_from_dict(data)   # the tuned config is valid
    text = (f"# cavityrom configuration tuned by `cavityrom rf --tune`: pi mode "
            f"{tuning['pi_mode_frequency_hz'] / 1e6:.6f} MHz, field flatness "
            f"{100 * tuning['field_flatness']:.2f} %\n") + config_toml(data)
    write_text(out / "tuned.toml", text)
    if options.get("tuned_config"):
        write_text(options["tuned_config"], text)


def _given(path: Path, config, options) -> Any:
    """An rf stage folder a user names (``--rf DIR``): read, checked, of the config's contour."""
    from ..geometry import build_geometry
    from .checks import check_rf_folder

    return check_rf_folder(path, build_geometry(config.geometry), "--rf")


OPTIONS = (
    Option("tune", "tune Req (and the end-cell lengths for flatness) to rf.target_frequency_hz "
           "first", type=bool, default=False),
    Option("min_flatness", f"field flatness the tuning must reach (with --tune; default "
           f"{DEFAULT_MIN_FLATNESS})", type=float, metavar="F"),
    Option("tuned_config", "also write the tuned configuration to FILE (with --tune; always: "
           "OUT/tuned.toml)", metavar="FILE", hashed=False),
    Option("figures", "skip the PNG figures", type=bool, default=True, flag="--no-figures"),
)

STAGE = Stage(name="rf", title="Accelerating mode", reads=("rf",), upstream=("geometry",),
              compute=_compute, save=_save, load=lambda folder, inputs: RFResult.load(folder),
              report=_report, check=_check, options=OPTIONS, export=_export, given=_given,
              command="rf",
              help="accelerating pi mode of the same contour and its RF figures of merit",
              beside=True)
