"""Computed spectra that reach the top of Table 2 for every support and harmonic.

:func:`table2_modes` asks :func:`cavityrom.fem.compute_modes` for ``config.modes.count`` elastic
modes of n = 0 and 1 and doubles the count for any (support, harmonic) whose highest computed
mode stays below ``fmax_hz``, so that the listing is complete up to ``fmax_hz``. Harmonic 2 (the
lowest shell harmonic) is probed and kept if any of its modes falls below ``fmax_hz``; the probe
is one free-free solve, since a support can only raise the frequencies (minimax principle).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import MaterialConfig
from ..errors import SolverError

logger = logging.getLogger(__name__)

__all__ = ["Table2Spectrum", "table2_modes", "probe_harmonic_modes", "covers", "MAX_COUNT"]

#: upper limit of elastic modes per (support, harmonic) when extending a spectrum
MAX_COUNT = 400


@dataclass
class Table2Spectrum:
    """Modes of all supports up to ``fmax_hz`` (n = 0, 1 and, if needed, 2).

    ``modes`` all modes used, n = 2 included if kept; ``harmonics`` the harmonics listed;
    ``counts`` the elastic-mode count that reached ``fmax_hz`` per (support, harmonic);
    ``lowest_hz`` the lowest elastic frequency per (support, harmonic) computed (for the probed
    harmonic only free-free, unless it was kept).
    """

    modes: list[Any]
    harmonics: list[int]
    counts: dict[tuple[str, int], int] = field(default_factory=dict)
    lowest_hz: dict[tuple[str, int], float] = field(default_factory=dict)


def _elastic_hz(modes: Sequence[Any], bc: str, harmonic: int) -> list[float]:
    return [m.frequency_hz for m in modes if m.bc == bc and m.harmonic == harmonic and m.family != "rigid"]


def covers(modes: Sequence[Any], bc: str, harmonic: int, fmax_hz: float) -> bool:
    """True if the elastic modes of (bc, harmonic) reach above ``fmax_hz`` (listing complete)."""
    f = _elastic_hz(modes, bc, harmonic)
    return bool(f) and max(f) > fmax_hz


def _lowest(modes, bc, n) -> float:
    f = _elastic_hz(modes, bc, n)
    return min(f) if f else float("nan")


def probe_harmonic_modes(
    mesh, facets: dict[str, np.ndarray], material: MaterialConfig, supports: Sequence[str],
    count: int, fmax_hz: float, harmonic: int = 2,
    end_mass_kg: tuple[float, float] = (0.0, 0.0),
) -> tuple["Table2Spectrum | None", float]:
    """The modes of ``harmonic`` up to ``fmax_hz`` if it has any there, else ``None``.

    Adding supports can only raise eigenvalues (Courant-Fischer minimax), so the lowest
    free-free mode of the harmonic bounds those of every support from below: one free-free
    solve decides. Returns the spectrum of the harmonic (all ``supports``, complete up to
    ``fmax_hz``) or ``None``, and that lowest free-free frequency.
    """
    from ..fem import compute_modes

    probe = compute_modes(mesh, facets, material, [harmonic], ["free-free"], 1,
                          end_mass_kg=end_mass_kg).modes
    low = _lowest(probe, "free-free", harmonic)
    if low > fmax_hz:
        logger.info(f"n = {harmonic}: lowest free-free mode {low:.1f} Hz > {fmax_hz:.1f} Hz "
                 "(a lower bound for every support), not listed")
        return None, low
    logger.info(f"n = {harmonic}: lowest free-free mode {low:.1f} Hz is inside the range, kept")
    return table2_modes(mesh, facets, material, supports, count, fmax_hz, [harmonic], None,
                        end_mass_kg), low


def table2_modes(
    mesh,
    facets: dict[str, np.ndarray],
    material: MaterialConfig,
    supports: Sequence[str],
    count: int,
    fmax_hz: float,
    harmonics: Sequence[int] = (0, 1),
    probe_harmonic: int | None = 2,
    end_mass_kg: tuple[float, float] = (0.0, 0.0),
    end_spring_n_per_m: float | None = None,
) -> Table2Spectrum:
    """Modes of every support up to ``fmax_hz`` for the given harmonics (plus a probed one).

    Parameters
    ----------
    mesh, facets
        r-z mesh and named facets (``CavityMesh.to_skfem()``).
    material : MaterialConfig
    supports : sequence of str
    count : int
        Elastic modes per (support, harmonic) of the first solve (``config.modes.count``).
    fmax_hz : float
        The spectrum must be complete up to this frequency.
    harmonics : sequence of int
        Harmonics always computed (n = 0, 1).
    probe_harmonic : int or None
        Also solve this harmonic (n = 2, the lowest shell harmonic) and keep it if a mode lies
        below ``fmax_hz``.
    end_mass_kg : (float, float)
        Lumped end masses (``geometry.end_mass_kg``) of the model, kg.
    end_spring_n_per_m : float or None
        The model's elastic end support (``supports.end_spring_n_per_m`` when on), N/m.
    """
    from ..fem import compute_modes

    harmonics = sorted(set(harmonics))
    model = {"end_mass_kg": end_mass_kg, "end_spring_n_per_m": end_spring_n_per_m}
    modes = list(compute_modes(mesh, facets, material, harmonics, list(supports), count,
                               **model).modes)
    counts = {(bc, n): count for bc in supports for n in harmonics}
    for bc in supports:
        for n in harmonics:
            k = count
            while not covers(modes, bc, n, fmax_hz):
                if k >= MAX_COUNT:
                    raise SolverError(
                        f"{bc}, n = {n}: {k} elastic modes stay below {fmax_hz:.1f} Hz "
                        f"(is the body tied down? limit {MAX_COUNT})")
                k = min(2 * k, MAX_COUNT)
                logger.info(f"{bc}, n = {n}: extending to {k} modes to reach {fmax_hz:.1f} Hz")
                extra = compute_modes(mesh, facets, material, [n], [bc], k, **model).modes
                modes = [m for m in modes if not (m.bc == bc and m.harmonic == n)] + extra
            counts[bc, n] = k
    used = list(harmonics)
    lowest_probe: dict[tuple[str, int], float] = {}
    if probe_harmonic is not None and probe_harmonic not in harmonics:
        sub, low = probe_harmonic_modes(mesh, facets, material, supports, count, fmax_hz,
                                        probe_harmonic, end_mass_kg)
        lowest_probe[("free-free", probe_harmonic)] = low
        if sub is not None:
            used.append(probe_harmonic)
            modes += sub.modes
            counts.update(sub.counts)
            lowest_probe.update(sub.lowest_hz)
    lowest = {(bc, n): _lowest(modes, bc, n) for bc in supports for n in harmonics}
    lowest.update(lowest_probe)
    modes.sort(key=lambda m: (list(supports).index(m.bc), m.harmonic, m.index))
    return Table2Spectrum(modes, used, counts, lowest)
