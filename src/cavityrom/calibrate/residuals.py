"""Targets <-> computed modes, and the weighted log-frequency residuals.

r_i = sqrt(w_i) · ln(f_model,i / f_target,i)  (so that Σ r_i² = Σ w_i ln²(f_model/f_target)).

Tied targets (family and harmonic given) take, rank by rank, the elastic modes of their
(support, family, harmonic) in the 3-D listing; the untied targets of a support are assigned
one-to-one to the remaining elastic modes with the compare stage's Hungarian assignment
(:func:`cavityrom.compare.matching.assign_one_to_one`, minimum Σ |ln f_t − ln f_m|). A
:class:`ModeRef` names the assigned mode (harmonic, index, 3-D copy), so the Jacobian's
perturbed solves read the frequency of the *same* mode.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..compare.matching import UNMATCHED, assign_one_to_one
from ..errors import SolverError
from .targets import Target

__all__ = ["ModeRef", "assign", "frequencies_of", "residuals"]


@dataclass(frozen=True)
class ModeRef:
    """A computed mode: support, harmonic, index (within its harmonic), 3-D copy, family, f."""

    support: str
    harmonic: int
    index: int
    copy: int
    family: str
    frequency_hz: float

    @property
    def ident(self) -> tuple:
        return (self.support, self.harmonic, self.index, self.copy)


def _ref(bc: str, e) -> ModeRef:
    f, family, harmonic, index, copy = e
    return ModeRef(bc, int(harmonic), int(index), int(copy), str(family), float(f))


def assign(targets: Sequence[Target], listing: Mapping[str, list]) -> list[ModeRef]:
    """The computed mode of every target (module docstring).

    Raises
    ------
    SolverError
        Fewer computed modes than targets of a group or a support (raise ``modes.count``).
    """
    out: list[ModeRef | None] = [None] * len(targets)
    used: set[tuple] = set()
    groups: dict[tuple, list[int]] = {}
    for i, t in enumerate(targets):
        if t.tied:
            groups.setdefault((t.support, t.family, t.harmonic), []).append(i)
    for (bc, family, n), idx in groups.items():
        cand = [e for e in listing[bc] if e[1] == family and e[2] == n]
        if len(cand) < len(idx):
            raise SolverError(f"{bc}: {len(idx)} tied {family} n = {n} targets but only "
                              f"{len(cand)} such modes computed; raise modes.count")
        for i, e in zip(sorted(idx, key=lambda i: targets[i].frequency_hz), cand):
            out[i] = _ref(bc, e)
            used.add(out[i].ident)
    for bc in dict.fromkeys(t.support for t in targets):
        idx = [i for i, t in enumerate(targets) if t.support == bc and not t.tied]
        if not idx:
            continue
        cand = [e for e in listing[bc] if (bc, int(e[2]), int(e[3]), int(e[4])) not in used]
        a = assign_one_to_one([targets[i].frequency_hz for i in idx], [e[0] for e in cand],
                              [False] * len(cand))
        if np.any(a == UNMATCHED):
            raise SolverError(f"{bc}: {len(idx)} untied targets but only {len(cand)} free "
                              "computed modes; raise modes.count")
        for i, j in zip(idx, a):
            out[i] = _ref(bc, cand[j])
    return out  # type: ignore[return-value]


def frequencies_of(refs: Sequence[ModeRef], listing: Mapping[str, list]) -> np.ndarray:
    """Frequencies of the modes ``refs`` in another listing (same harmonic, index and copy)."""
    table = {(bc, int(e[2]), int(e[3]), int(e[4])): float(e[0])
             for bc, rows in listing.items() for e in rows}
    try:
        return np.array([table[r.ident] for r in refs])
    except KeyError as exc:
        raise SolverError(f"mode {exc.args[0]} is missing from a perturbed solve") from None


def residuals(targets: Sequence[Target], model_hz: np.ndarray) -> np.ndarray:
    """r_i = sqrt(w_i) ln(f_model,i / f_target,i)."""
    w = np.sqrt([t.weight for t in targets])
    f = np.array([t.frequency_hz for t in targets])
    return w * np.log(np.asarray(model_hz, float) / f)
