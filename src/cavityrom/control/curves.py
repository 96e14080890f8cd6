"""The numbers behind the control stage's frequency figures: root locus, Bode curves, pole sets.

Everything here computes and returns plain data (arrays, named tuples); the figures of
:mod:`cavityrom.control.figures` only draw it. The root locus costs 2 ``n`` closed-loop
eigenvalue solves (82 by default), the rest one frequency response or one eigenvalue solve per
curve.

Examples
--------
>>> from cavityrom.control.design import design_controller
>>> from cavityrom.rom.model import ModalROM
>>> rom = ModalROM(bc="mid-fixed", normalisation="mass", frequencies_hz=[200.0],
...                modal_mass_kg=[1.0], damping_ratio=[0.01], b=[0.7], c=[0.35])
>>> locus = root_locus(design_controller(rom), n=5)
>>> locus.gamma.shape, locus.full_state.shape, locus.observer_based.shape
((5,), (5, 2), (5, 4))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .closed_loop import close_loop, damping_ratios, full_state_loop, open_loop
from .compensator import observer_based_controller
from .detuning import detuning_response
from .disturbance import MEASURED_LINES_HZ

if TYPE_CHECKING:  # pragma: no cover
    from .design import ControllerDesign
    from .study import ControlStudy

__all__ = ["RootLocus", "root_locus", "PoleSet", "FrequencyCurves", "frequency_curves",
           "DetuningSpectrum", "detuning_spectrum"]


class RootLocus(NamedTuple):
    """Closed-loop poles over a range of gains γ (unpacks as ``gamma, full_state, observer_based``)."""

    #: the gains γ (N s/m), shape (n,)
    gamma: np.ndarray
    #: poles of the full-state loop at each γ, shape (n, 2 modes)
    full_state: np.ndarray
    #: poles of the observer-based loop at each γ, shape (n, 4 modes)
    observer_based: np.ndarray


def root_locus(design: ControllerDesign, decades: float = 2.0, n: int = 41) -> RootLocus:
    """Closed-loop poles over γ = γ_design × 10^[−decades, decades], the observer kept.

    Parameters
    ----------
    design : ControllerDesign
        The design whose ROM, gain and observer are used.
    decades : float
        Half-width of the γ range in decades around the design gain.
    n : int
        Number of gains, log-spaced.

    Returns
    -------
    RootLocus
        The gains and, at each, the poles of the full-state and the observer-based loop.
    """
    gam = design.gamma * np.logspace(-decades, decades, n)
    fs, ob = [], []
    for g in gam:
        fs.append(full_state_loop(design.rom, g).poles())
        ob.append(close_loop(design.rom, observer_based_controller(design.rom, g, design.observer)).poles())
    return RootLocus(gam, np.array(fs), np.array(ob))


class PoleSet(NamedTuple):
    """A named set of closed-loop poles and the damping ratio ζ = −Re s/|s| of each."""

    name: str
    poles: np.ndarray
    damping: np.ndarray


@dataclass(frozen=True)
class FrequencyCurves:
    """What the Bode, controller, root-locus and spillover figures draw (see
    :func:`frequency_curves`)."""

    #: frequencies of the loop Bode plot (Hz)
    bode_hz: np.ndarray
    #: (name, complex end displacement per N of disturbance at ``bode_hz``) of each loop
    bode: tuple[tuple[str, np.ndarray], ...]
    #: frequencies of the controller's response (Hz)
    controller_hz: np.ndarray
    #: the controller's U(s)/Y(s) at ``controller_hz`` (N/m)
    controller: np.ndarray
    #: the design ROM's mode frequencies (Hz)
    mode_hz: np.ndarray
    root_locus: RootLocus
    #: poles of the observer-based and the open loop on the design ROM
    design_poles: np.ndarray
    open_poles: np.ndarray
    #: the pole sets of the spillover figure
    pole_sets: tuple[PoleSet, ...]
    #: spillover verdict on the full model; None when no full model was given
    spillover_stable: bool | None


def _pole_set(name: str, poles: np.ndarray) -> PoleSet:
    return PoleSet(name, poles, damping_ratios(poles))


def frequency_curves(study: ControlStudy) -> FrequencyCurves:
    """The curves and poles of the frequency figures of a control study.

    Parameters
    ----------
    study : ControlStudy
        A study from :func:`~cavityrom.control.study.run_control_study`.

    Returns
    -------
    FrequencyCurves
        Frequency responses on log grids spanning the measured lines to 1.3 times the highest
        mode (of the full model when given), the root locus of :func:`root_locus`, and the
        closed-loop pole sets (on the full model when given, else on the design ROM).
    """
    rom = study.rom
    fmax = float(rom.frequencies_hz.max())
    if study.full_rom is not None:
        fmax = max(fmax, float(study.full_rom.frequencies_hz.max()))
    low = max(1.0, 0.2 * MEASURED_LINES_HZ.min())
    f = np.unique(np.concatenate([np.geomspace(low, 1.3 * fmax, 1500), rom.frequencies_hz]))
    loops = [("open loop", study.open_loop), ("observer-based", study.closed_loop),
             ("full-state", study.full_state)]
    if study.full_rom is not None and study.full_closed_loop is not None:
        loops.append(("open loop, full model", open_loop(study.full_rom)))
        if study.full_closed_loop.is_stable:
            loops.append(("observer-based, full model", study.full_closed_loop))
    fk = np.geomspace(low, 1.3 * fmax, 1200)

    if study.spillover is not None:
        sets = (_pole_set("design on the full model", study.spillover.poles),
                _pole_set("collocated velocity remedy",
                          full_state_loop(study.full_rom, study.design.gamma).poles()),
                _pole_set("open loop, full model", open_loop(study.full_rom).poles()))
    else:
        sets = (_pole_set("design ROM", study.closed_loop.poles()),)
    return FrequencyCurves(
        bode_hz=f, bode=tuple((name, loop.frequency_response(f, "y")) for name, loop in loops),
        controller_hz=fk, controller=study.design.controller.frequency_response(fk),
        mode_hz=rom.frequencies_hz, root_locus=root_locus(study.design),
        design_poles=study.closed_loop.poles(), open_poles=study.open_loop.poles(),
        pole_sets=sets, spillover_stable=None if study.spillover is None else bool(study.spillover.stable))


@dataclass(frozen=True)
class DetuningSpectrum:
    """The π-mode detuning per N of disturbance, open and closed loop (see :func:`detuning_spectrum`)."""

    #: frequencies (Hz)
    frequencies_hz: np.ndarray
    #: complex Δf/d (Hz/N) of the open and the closed loop at ``frequencies_hz``
    open: np.ndarray
    closed: np.ndarray
    #: the study's detuning record (``ControlStudy.detuning``): lines, half-bandwidth, amplitude
    summary: dict


def detuning_spectrum(study: ControlStudy) -> DetuningSpectrum:
    """Δf/d of the open and the closed loop around the study's detuning plant.

    Parameters
    ----------
    study : ControlStudy
        A study whose ROM carries the detuning row (``study.detuning`` is not None).

    Returns
    -------
    DetuningSpectrum
        800 log-spaced frequencies from 0.3 times the lowest to 3 times the highest mode.
    """
    rom, ol, cl = study.detuning_loops
    f = np.logspace(np.log10(max(1.0, 0.3 * rom.frequencies_hz.min())), np.log10(3 * rom.frequencies_hz.max()), 800)
    return DetuningSpectrum(f, detuning_response(ol, rom, f), detuning_response(cl, rom, f), study.detuning)
