"""One-to-one assignment of the paper's Table 2 entries to computed modes.

Each paper entry gets its own computed mode (no computed mode serves two entries), chosen to
minimise the total distance ``sum |ln f_paper - ln f_computed|`` over the whole column with the
Hungarian algorithm (:func:`scipy.optimize.linear_sum_assignment`). Matching each entry to its
nearest mode instead can give two entries the same mode, and a greedy "closest pair first"
rule can lock in a pair that forces a much worse match elsewhere.

Zeros are not on a log axis: a paper zero (a rigid-body mode) is matched to a computed rigid
mode, never to an elastic one, and a computed rigid mode never to a non-zero paper entry. Paper
zeros that find no rigid mode, and entries for which no candidate is left, stay unmatched.

Notes
-----
**Ties are broken by rule, not by round-off.** The primary cost ``P = sum |d|``, with
``d = ln f_paper - ln f_computed``, is often tied exactly: when every chosen computed mode of a
column lies above (or every one below) its paper entry, ``P = |sum ln f_c - sum ln f_p|`` is
the same for every permutation of the same modes, and the Hungarian algorithm would let the
last bits of the cost matrix (1e-16, different on another machine or BLAS) pick one. The
assignment is therefore lexicographic, in three keys:

1. **Primary**, ``P``, to within :data:`TIE_TOL` (1e-6 in summed |ln f|, i.e. a relative
   frequency change of 1e-6 summed over the column: ten times the 1e-7 float64 floor of the
   lowest modes, and 1e5 times the 1e-11 noise that decided the small cavity's mid-fixed column).
2. **Secondary**, ``S = sum d**2``. Both keys go into one Hungarian solve of
   ``|d| + eps d**2`` with ``eps = TIE_TOL / (m max(1, max d**2))`` over the ``m`` non-zero
   paper entries and every candidate. If ``A`` minimises it and ``A*`` minimises ``P``, then
   ``P(A) - P(A*) <= eps (S(A*) - S(A)) <= eps m max d**2 <= TIE_TOL``: the result is
   primary-optimal to within :data:`TIE_TOL`, and among primary ties the one of least ``S``
   wins with a margin ``eps dS`` (1e-8 for the swap of 1146.86 and 593.70 Hz in the small
   cavity's column) far above the round-off of the cost (1e-14).
3. **Order-preserving**: the chosen modes are paired with the paper entries in order, the
   lowest paper frequency with the lowest chosen computed frequency, and so on (ties in
   frequency by index: paper mode number, candidate position). This un-crossing needs no
   tolerance: ``|d|`` and ``d**2`` are convex in ``d``, so for ``p <= p'`` and ``c <= c'`` the
   uncrossed pairs cost at most the crossed ones in both keys (the Monge property of a convex
   function of ``ln p - ln c``); it decides what the secondary key cannot, such as twin copies
   of one 3-D mode or modes equal to the last bits.

For a column whose modes all lie above the paper's the result is the sorted pairing, which is
also what the secondary key alone gives (rearrangement inequality). A genuine near tie between
two *sets* of modes (an entry halfway, on the log axis, between two modes) stays decided by
the numbers; :class:`Table2Row` names such alternatives in ``near_tie_hz``.

Examples
--------
>>> assign_one_to_one([0.0, 10.0, 11.5], [0.0, 11.0, 13.0], computed_rigid=[True, False, False])
array([0, 1, 2])

All computed modes above the paper's: every permutation costs the same ``P``; the lowest entry
takes the lowest mode.

>>> assign_one_to_one([40.0, 19.0, 46.0], [1147.0, 594.0, 620.0]).tolist()
[2, 1, 0]
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import InputError
from ..paper import PAPER_TABLE2_HZ, check_supports
from .listing import ListedMode, listing_3d

__all__ = ["UNMATCHED", "NEAR_TIE", "TIE_TOL", "assign_one_to_one", "assignment_cost", "Table2Row", "match_table2"]

#: Index returned for a paper entry without a computed partner.
UNMATCHED = -1
#: Another mode within this much |ln f| of the assigned one's distance counts as a near tie.
NEAR_TIE = 0.02
#: Primary cost (summed |ln f|) the tie-break of :func:`assign_one_to_one` may give up, at most.
TIE_TOL = 1e-6


def assign_one_to_one(
    paper_hz: Iterable[float],
    computed_hz: Iterable[float],
    computed_rigid: Iterable[bool] | None = None,
) -> np.ndarray:
    """Optimal one-to-one assignment of paper frequencies to computed frequencies.

    Parameters
    ----------
    paper_hz : array_like, shape (m,)
        Reference frequencies, >= 0; zeros denote rigid-body modes.
    computed_hz : array_like, shape (k,)
        Candidate frequencies, >= 0.
    computed_rigid : array_like of bool, shape (k,), optional
        Which candidates are rigid-body modes (default: those with frequency 0).

    Returns
    -------
    ndarray of int, shape (m,)
        Index into ``computed_hz`` for each paper entry, :data:`UNMATCHED` (-1) if none; no
        index appears twice. Paper zeros take the rigid candidates in their given order; the
        non-zero entries are assigned among the elastic candidates by minimising
        ``sum |ln(f_paper / f_computed)|``, ties broken as the module notes describe (least
        ``sum ln(f_paper / f_computed)**2``, then in order).
    """
    paper = np.asarray(list(paper_hz), dtype=float)
    computed = np.asarray(list(computed_hz), dtype=float)
    if np.any(~np.isfinite(paper)) or np.any(paper < 0):
        raise InputError("paper_hz", "frequencies must be finite and >= 0 Hz")
    if np.any(~np.isfinite(computed)) or np.any(computed < 0):
        raise InputError("computed_hz", "frequencies must be finite and >= 0 Hz")
    rigid = computed == 0 if computed_rigid is None else np.asarray(list(computed_rigid), bool)
    if rigid.shape != computed.shape:
        raise InputError("computed_rigid", f"needs {computed.size} flags, got {rigid.size}")
    if np.any(~rigid & (computed == 0)):
        raise InputError("computed_hz", "an elastic (non-rigid) candidate has frequency 0 Hz")

    result = np.full(paper.size, UNMATCHED, dtype=int)
    # zeros of the paper <-> rigid modes, in order
    paper_zero = np.flatnonzero(paper == 0)
    rigid_idx = np.flatnonzero(rigid)
    n0 = min(paper_zero.size, rigid_idx.size)
    result[paper_zero[:n0]] = rigid_idx[:n0]
    # non-zero entries <-> elastic modes: Hungarian on |log f| differences
    rows = np.flatnonzero(paper > 0)
    cols = np.flatnonzero(~rigid)
    if rows.size and cols.size:
        r, c = _lexicographic(paper[rows], computed[cols])
        result[rows[r]] = cols[c]
    return result


def _lexicographic(paper: np.ndarray, computed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the assignment of positive ``paper`` to positive ``computed``:
    least ``sum |d|`` (to :data:`TIE_TOL`), then least ``sum d**2``, then order-preserving."""
    d = np.log(paper)[:, None] - np.log(computed)[None, :]
    eps = TIE_TOL / (paper.size * max(1.0, float(np.max(d * d))))
    r, c = linear_sum_assignment(np.abs(d) + eps * d * d)
    # pair the chosen modes with the entries in order (stable sorts: ties by position)
    order_r = r[np.argsort(paper[r], kind="stable")]
    order_c = np.sort(c)[np.argsort(computed[np.sort(c)], kind="stable")]
    return order_r, order_c


def assignment_cost(paper_hz: Iterable[float], computed_hz: Iterable[float], assignment) -> float:
    """Total ``sum |ln f_paper - ln f_computed|`` of the matched non-zero pairs."""
    paper = np.asarray(list(paper_hz), dtype=float)
    computed = np.asarray(list(computed_hz), dtype=float)
    a = np.asarray(assignment)
    ok = (a != UNMATCHED) & (paper > 0)
    return float(np.sum(np.abs(np.log(paper[ok]) - np.log(computed[a[ok]]))))


@dataclass(frozen=True)
class Table2Row:
    """One paper entry and the computed mode assigned to it (one row of ``table2.csv``).

    ``relative_difference`` is ``(computed_hz - paper_hz) / paper_hz``; 0 for a paper zero
    matched to a rigid mode; NaN when unmatched (``computed_hz`` NaN, ``family`` "",
    ``harmonic`` -1). ``near_tie_hz`` names another computed mode that lies nearly as close
    (within :data:`NEAR_TIE` in |ln f|) and is of another family or at a clearly different
    frequency — an assignment a small model change could flip.
    """

    support: str
    paper_mode: int
    paper_hz: float
    computed_hz: float
    family: str
    harmonic: int
    relative_difference: float
    index: int = -1
    copy: int = 0
    near_tie_hz: float = float("nan")

    CSV_COLUMNS = (
        "support", "paper_mode", "paper_hz", "computed_hz", "family", "harmonic",
        "relative_difference",
    )


def _candidates(listing: list[ListedMode], fmax_hz: float | None, paper_hz) -> list[ListedMode]:
    """Listed modes up to ``fmax_hz``, extended by the next elastic ones if fewer elastic modes
    than non-zero paper entries lie below it (rigid modes, all at 0 Hz, serve only zeros)."""
    if fmax_hz is None:
        return listing
    inside = [e for e in listing if e.frequency_hz <= fmax_hz]
    short = sum(f > 0 for f in paper_hz) - sum(not e.is_rigid for e in inside)
    return inside + [e for e in listing if e.frequency_hz > fmax_hz][: max(short, 0)]


def match_table2(
    modes: Iterable[Any],
    supports: Iterable[str] | None = None,
    fmax_hz: float | None = None,
) -> list[Table2Row]:
    """Match every Table 2 entry of the given supports to a computed mode, one-to-one per support.

    Parameters
    ----------
    modes : iterable of Mode
        Computed modes (``ModalResult.modes``), all supports mixed.
    supports : iterable of str, optional
        Supports to match (default: the four columns of Table 2).
    fmax_hz : float, optional
        Candidates are the 3-D listing (:func:`~cavityrom.compare.listing.listing_3d`) up to this
        frequency (extended by the next modes if a column would otherwise run short); ``None``
        uses every computed mode. A fixed limit keeps the result independent of how many modes
        above it happen to have been computed.

    Returns
    -------
    list of Table2Row
        Support by support, in the table's mode order.
    """
    modes = list(modes)
    rows: list[Table2Row] = []
    for bc in check_supports(PAPER_TABLE2_HZ if supports is None else supports):
        paper = PAPER_TABLE2_HZ[bc]
        cand = _candidates(listing_3d(modes, bc), fmax_hz, paper)
        assigned = assign_one_to_one(
            paper, [e.frequency_hz for e in cand], [e.is_rigid for e in cand]
        )
        for i, (fp, j) in enumerate(zip(paper, assigned)):
            if j == UNMATCHED:
                rows.append(Table2Row(bc, i + 1, fp, float("nan"), "", -1, float("nan")))
                continue
            e = cand[j]
            rel = 0.0 if fp == 0 else (e.frequency_hz - fp) / fp
            tie = float("nan")
            if fp > 0:
                d0 = abs(math.log(fp / e.frequency_hz))
                # a different mode that is nearly as close *and* either of another family or at
                # a clearly different frequency (near-degenerate twins of one family do not count)
                others = [c.frequency_hz for c in cand if not c.is_rigid
                          and (c.harmonic, c.index) != (e.harmonic, e.index)
                          and (c.family != e.family
                               or abs(math.log(c.frequency_hz / e.frequency_hz)) > NEAR_TIE)]
                if others:
                    f_alt = min(others, key=lambda f: abs(math.log(fp / f)))
                    if abs(math.log(fp / f_alt)) - d0 < NEAR_TIE:
                        tie = f_alt
            rows.append(Table2Row(bc, i + 1, fp, e.frequency_hz, e.family, e.harmonic, rel,
                                  e.index, e.copy, tie))
    return rows
