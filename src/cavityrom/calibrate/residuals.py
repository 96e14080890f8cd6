"""Targets <-> computed modes, and the weighted log-frequency residuals.

r_i = sqrt(w_i) · ln(f_model,i / f_target,i)  (so that Σ r_i² = Σ w_i ln²(f_model/f_target)).

Tied targets (family and harmonic given) take, rank by rank, the distinct elastic modes (first
3-D copy) of their (support, family, harmonic); the untied targets of a support are assigned
one-to-one to the remaining elastic modes with the compare stage's Hungarian assignment
(:func:`cavityrom.compare.matching.assign_one_to_one`, minimum Σ |ln f_t − ln f_m|).

A :class:`ModeRef` names the assigned mode by its *symmetry block* and its rank in it, so the
Jacobian's perturbed solves read the frequency of the *same* mode: at n = 0 the torsional
(U_θ) and the r-z (longitudinal and breathing) modes are exactly uncoupled blocks, at n >= 1
each harmonic is one block. Within one block eigenvalues of a smooth one-parameter family do
not cross (von Neumann–Wigner: crossings are avoided), so the k-th mode of a block stays the
k-th under a small perturbation, while modes of different blocks may cross freely (a torsional
and a longitudinal mode of one support, whose indices within n = 0 then swap).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..compare.matching import UNMATCHED, assign_one_to_one
from ..errors import SolverError
from .targets import Target

__all__ = ["ModeRef", "assign", "frequencies_of", "residuals", "block_of", "mean_errors_by_support"]


def block_of(harmonic: int, family: str) -> str:
    """The uncoupled block of a mode: ``torsional`` or ``r-z`` at n = 0, ``n`` at n >= 1."""
    if int(harmonic) == 0:
        return "torsional" if family == "torsional" else "r-z"
    return str(int(harmonic))


def _ranked(bc: str, rows) -> list[tuple]:
    """Entries of one support with their rank (1, 2, ...) among the distinct modes of their block."""
    rank: dict[str, int] = {}
    seen: dict[tuple, int] = {}
    out = []
    for e in sorted(rows, key=lambda e: (int(e[2]), int(e[3]), int(e[4]))):
        block = block_of(e[2], e[1])
        ident = (int(e[2]), int(e[3]))
        if ident not in seen:
            rank[block] = rank.get(block, 0) + 1
            seen[ident] = rank[block]
        out.append((*e, block, seen[ident]))
    return sorted(out, key=lambda e: (e[0], int(e[2]), int(e[3]), int(e[4])))


@dataclass(frozen=True)
class ModeRef:
    """A computed mode: support, harmonic, index (within its harmonic), 3-D copy, family, f,
    and its block and rank in the block (what identifies it across perturbed solves)."""

    support: str
    harmonic: int
    index: int
    copy: int
    family: str
    frequency_hz: float
    block: str = ""
    rank: int = 0

    @property
    def ident(self) -> tuple:
        return (self.support, self.block, self.rank, self.copy)


def _ref(bc: str, e) -> ModeRef:
    f, family, harmonic, index, copy, block, rank = e
    return ModeRef(bc, int(harmonic), int(index), int(copy), str(family), float(f), block,
                   int(rank))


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
    ranked = {bc: _ranked(bc, rows) for bc, rows in listing.items()}
    for (bc, family, n), idx in groups.items():
        cand = [e for e in ranked[bc] if e[1] == family and e[2] == n and int(e[4]) == 0]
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
        cand = [e for e in ranked[bc] if (bc, e[5], e[6], int(e[4])) not in used]
        a = assign_one_to_one([targets[i].frequency_hz for i in idx], [e[0] for e in cand],
                              [False] * len(cand))
        if np.any(a == UNMATCHED):
            raise SolverError(f"{bc}: {len(idx)} untied targets but only {len(cand)} free "
                              "computed modes; raise modes.count")
        for i, j in zip(idx, a):
            out[i] = _ref(bc, cand[j])
    return out  # type: ignore[return-value]


def frequencies_of(refs: Sequence[ModeRef], listing: Mapping[str, list]) -> np.ndarray:
    """Frequencies of the modes ``refs`` in another listing (same block, rank and copy)."""
    table = {(bc, e[5], e[6], int(e[4])): float(e[0])
             for bc, rows in listing.items() for e in _ranked(bc, rows)}
    try:
        return np.array([table[r.ident] for r in refs])
    except KeyError as exc:
        raise SolverError(f"mode {exc.args[0]} is missing from a perturbed solve") from None


def residuals(targets: Sequence[Target], model_hz: np.ndarray) -> np.ndarray:
    """r_i = sqrt(w_i) ln(f_model,i / f_target,i)."""
    w = np.sqrt([t.weight for t in targets])
    f = np.array([t.frequency_hz for t in targets])
    return w * np.log(np.asarray(model_hz, float) / f)


def mean_errors_by_support(targets: Sequence[Target], model_hz: Sequence[float]) -> dict[str, float]:
    """Mean |f_model / f_target − 1| of the targets of each support (the compare stage's measure)."""
    out: dict[str, list[float]] = {}
    for t, f in zip(targets, model_hz):
        out.setdefault(t.support, []).append(abs(float(f) / t.frequency_hz - 1.0))
    return {bc: float(np.mean(v)) for bc, v in out.items()}
