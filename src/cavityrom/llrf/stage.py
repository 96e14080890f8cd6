"""The llrf stage: the cavity field under microphonics and the Lorentz force with the RF and
piezo loops closed (:func:`analyse`), its files and its report section.

Reads ``llrf`` and ``control.disturbance_force_n`` (the default microphonic line amplitude);
upstream ``rf`` (the π mode, Q_L), ``detuning`` (the static K_L of the support), ``rom`` (the
detuning plant with its Lorentz and pressure inputs) and, when it can exist, ``control`` (the
mechanical controller).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._io import write_text
from ..errors import InputError
from ..report import Figure, Section
from ..stage import Option, Output, Stage
from .cavity import MAX_T_OMEGA_HALF
from .sources import DetuningSeries, check_detuning_csv

if TYPE_CHECKING:
    from .study import LLRFResult

__all__ = ["analyse", "STAGE"]

logger = logging.getLogger(__name__)


#: the most samples of one CW case (its time, about 1 us per sample, and its ~20 arrays stay
#: small: the stage needs no entry in the mesh budget)
MAX_SAMPLES = 2_000_000


def analyse(rf: Any, detuning: Any, roms: Any, control: Any, config: Any,
            detuning_csv: dict | None = None) -> "LLRFResult":
    """The LLRF study: ``cr.llrf.analyse(rf, detuning, roms, control, cfg)``.

    Parameters
    ----------
    rf, detuning, roms, control
        The artifacts of those stages (``control`` may be None: no mechanical-controller case).
    config : Config or ConfigPart
        Reads ``llrf`` and ``control.disturbance_force_n``.
    detuning_csv : dict, optional
        A measured detuning series (:func:`cavityrom.llrf.sources.check_detuning_csv`).

    Returns
    -------
    LLRFResult
    """
    from .study import analyse_llrf

    series = None if detuning_csv is None else DetuningSeries.from_option(detuning_csv)
    return analyse_llrf(rf, detuning, roms, control, config, series)


def _check(config, options) -> None:
    """Before any work: the sample time against the half-bandwidth (Q_L and the target
    frequency of the config), the loop delay, the CSV."""
    llrf = config.llrf
    omega_half = 2 * math.pi * config.rf.target_frequency_hz / (2 * config.rf.loaded_q)
    t_omega = llrf.sample_time_us * 1e-6 * omega_half
    if t_omega > MAX_T_OMEGA_HALF:
        raise InputError("llrf.sample_time_us",
                         f"{llrf.sample_time_us:g} us is too long for the half-bandwidth "
                         f"{omega_half / (2 * math.pi):.4g} Hz (rf.loaded_q = {config.rf.loaded_q:g}): "
                         f"T w_half = {t_omega:.3g} must be <= {MAX_T_OMEGA_HALF:g}, i.e. T <= "
                         f"{MAX_T_OMEGA_HALF / omega_half * 1e6:.4g} us")
    samples = llrf.duration_ms * 1e3 / llrf.sample_time_us
    if samples > MAX_SAMPLES:
        raise InputError("llrf.duration_ms", f"{llrf.duration_ms:g} ms at {llrf.sample_time_us:g} us "
                                             f"is {samples:.3g} samples; at most {MAX_SAMPLES:.0e} "
                                             "are simulated (about 1 s and 0.3 GB per case)")
    check_detuning_csv(options.get("detuning_csv"))


def _compute(inputs, part, options) -> "LLRFResult":
    return analyse(inputs["rf"], inputs["detuning"], inputs["rom"], inputs.get("control"), part,
                   options.get("detuning_csv"))


def _save(result: "LLRFResult", folder: Path, options) -> None:
    import functools

    from ..executor import current
    from .figures import FIGURES, write_figures
    from .result import save_result
    from .summary import summary_markdown

    save_result(result, folder)
    if options.get("figures", True):
        # two halves through the run's executor (two processes on two cores, in turn when serial)
        names = list(FIGURES)
        current().map([functools.partial(write_figures, result, folder, half)
                       for half in (names[0::2], names[1::2])], "llrf figures", local=True)
    write_text(folder / "summary.md", summary_markdown(result))


def _load(folder: Path, inputs) -> "LLRFResult":
    from .result import load_result

    return load_result(folder)


def _report(result: "LLRFResult", folder: Path) -> list[Section]:
    from .figures import FIGURES
    from .summary import summary_markdown

    return [Section("LLRF: the cavity field with the RF and piezo loops closed",
                    summary_markdown(result, heading=False),
                    [Figure(folder / name, caption) for name, caption in FIGURES.items()
                     if (folder / name).is_file()])]


OPTIONS = (
    Option("detuning_csv", "a measured detuning series, CSV of time (s), detuning (Hz), added in "
           "every case", metavar="FILE", check=check_detuning_csv),
    Option("figures", "skip the PNG figures", type=bool, default=True, flag="--no-figures"),
)

OUTPUTS = (
    Output("llrf", {"llrf": {"figures": False}},
           lambda a, c: {"llrf_amplitude_error_rms_percent":
                         a["llrf"].cases["rf_feedback"]["amplitude_error_rms_percent"],
                         "llrf_phase_error_rms_deg": a["llrf"].cases["rf_feedback"]["phase_error_rms_deg"],
                         "llrf_forward_power_kw": a["llrf"].operating_point["forward_power_kw"],
                         "llrf_lorentz_hz_per_mv_m2":
                         a["llrf"].lorentz["lorentz_coefficient_modal_sum_hz_per_mv_m2"]},
           "CW field errors with the RF feedback (rms amplitude %, rms phase deg), forward power "
           "(kW) and the plant's K_L (Hz/(MV/m)^2)"),
)

STAGE = Stage(name="llrf", title="LLRF", reads=("llrf", "control.disturbance_force_n"),
              upstream=("rf", "detuning", "rom"), optional_upstream=("control",),
              compute=_compute, save=_save, load=_load, report=_report, check=_check,
              options=OPTIONS, command="llrf",
              help="cavity field under microphonics and the Lorentz force, loops closed",
              outputs=OUTPUTS)
