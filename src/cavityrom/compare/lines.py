"""The measured microphonic lines against the computed spectra of the four supports.

For each support and each measured line, the nearest computed elastic mode (any family) and
its distance. The paper concludes (Section 6) that the free-mid-fixed support matches the
measured lines best; :func:`lines_verdict` checks that claim on our spectra.

The score
---------
A denser spectrum sits closer to *any* set of frequencies, so the raw distance alone rewards
the support with the most modes in the band. The score of a support is therefore

    score = mean over lines of |ln(f_line / f_nearest)|
            / mean over a log-uniform grid of the band of |ln(f / f_nearest)|,

the mean log distance of the measured lines to the nearest mode divided by the same mean for
frequencies spread evenly (on a log axis) over the band of the lines, [min line, max line]
widened by 10 % each side. 1 is what chance gives; below 1 the lines sit closer to the modes than
random frequencies would; the smallest score matches best. The raw mean log distance (≈ the
mean relative distance) and the number of lines within 5 % of a mode are reported as well.

How far below 1 is meaningful for seven lines is given by ``p_value``: the fraction of sets of
seven log-uniform random "lines" in the band (fixed seed, 4000 sets) whose mean log distance is
no larger than that of the measured lines. A small p (say < 0.05) means the measured lines sit
closer to that spectrum than chance explains; p near 0.5 or above means no evidence either way.

The verdict picks the best of several supports, and the best of k p-values is small by chance
more often than one is. Whether the best match beats chance is therefore decided by
``best_p_value``: the fraction of the same random sets whose *best* score over all the scored
supports is no larger than the best measured score (the max-statistic correction; the same
4000 sets serve every support).

Examples
--------
>>> res = nearest_modes([10.0, 31.0], [9.5, 30.0, 100.0])
>>> [round(r.nearest_hz, 1) for r in res], [round(r.relative_distance, 3) for r in res]
([9.5, 30.0], [-0.05, -0.032])
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..paper import MEASURED_LINES_HZ
from .listing import distinct_elastic, listing_3d

__all__ = [
    "LineMatch",
    "SupportLineScore",
    "LinesVerdict",
    "nearest_modes",
    "line_score",
    "lines_verdict",
    "CLOSE_RELATIVE",
]

#: A line counts as "close" to a mode within this relative distance.
CLOSE_RELATIVE = 0.05
_BAND_MARGIN = 1.10
_GRID_POINTS = 4001
_RANDOM_SETS = 4000
_SEED = 20240601


@dataclass(frozen=True)
class LineMatch:
    """Nearest computed mode of one measured line (``relative_distance = (f_mode - f_line)/f_line``)."""

    line_hz: float
    nearest_hz: float
    distance_hz: float
    relative_distance: float
    family: str = ""
    harmonic: int = -1
    index: int = -1


@dataclass(frozen=True)
class SupportLineScore:
    """Score of one spectrum against the lines (see the module docstring)."""

    support: str
    source: str                     # "computed" or "paper"
    mean_log_distance: float        # mean |ln(f_line / f_nearest)|
    chance_log_distance: float      # the same for a log-uniform grid of the band
    score: float                    # ratio of the two; < 1 better than chance
    close_lines: int                # lines within CLOSE_RELATIVE of a mode
    modes_in_band: int              # distinct computed frequencies inside the band
    p_value: float = float("nan")   # chance of random lines sitting as close (see module doc)
    matches: list[LineMatch] = field(default_factory=list)


@dataclass(frozen=True)
class LinesVerdict:
    """Which support's spectrum matches the lines best, and whether that is the paper's claim."""

    scores: list[SupportLineScore]
    best_support: str
    paper_claim_support: str
    agrees_with_paper: bool
    better_than_chance: bool
    text: str
    best_p_value: float = float("nan")  # chance of random lines scoring as well on any support


def nearest_modes(
    lines_hz: Iterable[float],
    mode_hz: Sequence[float],
    families: Sequence[str] | None = None,
    harmonics: Sequence[int] | None = None,
    indices: Sequence[int] | None = None,
) -> list[LineMatch]:
    """Nearest mode (on a log axis) of each line; modes at 0 Hz are ignored."""
    f = np.asarray(mode_hz, dtype=float)
    keep = np.flatnonzero(f > 0)
    if keep.size == 0:
        raise InputError("mode_hz", "no elastic mode (> 0 Hz) to compare the lines with")
    out = []
    for line in lines_hz:
        if not line > 0:
            raise InputError("lines_hz", f"lines must be > 0 Hz, got {line}")
        j = keep[np.argmin(np.abs(np.log(f[keep] / line)))]
        out.append(
            LineMatch(
                float(line), float(f[j]), float(f[j] - line), float((f[j] - line) / line),
                families[j] if families is not None else "",
                int(harmonics[j]) if harmonics is not None else -1,
                int(indices[j]) if indices is not None else -1,
            )
        )
    return out


def _nearest_log_distance(targets: np.ndarray, f: np.ndarray) -> np.ndarray:
    """|ln(target / f_nearest)| of every target (any shape) to the modes ``f`` (all > 0)."""
    return np.min(np.abs(np.log(targets[..., None] / f)), axis=-1)


def _band(lines: np.ndarray) -> tuple[float, float]:
    return lines.min() / _BAND_MARGIN, lines.max() * _BAND_MARGIN


def _random_sets_distance(lines: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Mean nearest log distance of each of the ``_RANDOM_SETS`` sets of random lines (as many
    as ``lines``, log-uniform in the band, fixed seed: the same sets for every spectrum)."""
    lo, hi = _band(lines)
    rng = np.random.default_rng(_SEED)
    random_lines = np.exp(rng.uniform(np.log(lo), np.log(hi), (_RANDOM_SETS, lines.size)))
    return _nearest_log_distance(random_lines, f).mean(axis=1)


def line_score(
    support: str,
    mode_hz: Sequence[float],
    lines_hz: Sequence[float] = MEASURED_LINES_HZ,
    source: str = "computed",
    families: Sequence[str] | None = None,
    harmonics: Sequence[int] | None = None,
    indices: Sequence[int] | None = None,
) -> SupportLineScore:
    """Score one spectrum against the lines (see the module docstring for the definition)."""
    return _line_score(support, mode_hz, lines_hz, source, families, harmonics, indices)[0]


def _line_score(support, mode_hz, lines_hz, source, families=None, harmonics=None, indices=None):
    """:func:`line_score` and the scores of the random sets of lines (for the verdict)."""
    lines = np.asarray(lines_hz, dtype=float)
    f = np.asarray(mode_hz, dtype=float)
    matches = nearest_modes(lines, f, families, harmonics, indices)
    fe = f[f > 0]
    lo, hi = _band(lines)
    mean = float(_nearest_log_distance(lines, fe).mean())
    chance = float(_nearest_log_distance(np.geomspace(lo, hi, _GRID_POINTS), fe).mean())
    in_band = np.unique(np.round(f[(f >= lo) & (f <= hi)], 9)).size
    close = sum(abs(m.relative_distance) <= CLOSE_RELATIVE for m in matches)
    random_d = _random_sets_distance(lines, fe)
    p = float(np.mean(random_d <= mean + 1e-12))
    score = SupportLineScore(support, source, mean, chance, mean / chance, int(close), int(in_band),
                             p, matches)
    return score, random_d / chance


def lines_verdict(
    modes: Iterable[Any],
    supports: Sequence[str],
    lines_hz: Sequence[float] = MEASURED_LINES_HZ,
    paper_table: dict[str, Sequence[float]] | None = None,
    paper_claim_support: str = "mid-fixed",
) -> LinesVerdict:
    """Score the computed spectrum of each support against the lines; say which matches best.

    Parameters
    ----------
    modes : iterable of Mode
        Computed modes (all supports); every elastic mode of every family counts.
    supports : sequence of str
        Supports to score.
    lines_hz : sequence of float
        Measured lines (default: the paper's seven).
    paper_table : dict, optional
        If given (e.g. ``PAPER_TABLE2_HZ``), the paper's own columns are scored too, so the
        reader sees whether the paper's claim holds for its own numbers.
    paper_claim_support : str
        The support the paper says matches best (free-mid-fixed).
    """
    modes = list(modes)
    lines = np.asarray(lines_hz, dtype=float)
    scores, random_scores = [], []
    for bc in supports:
        elastic = distinct_elastic(listing_3d(modes, bc))
        if not elastic:
            raise InputError("modes", f"no elastic mode computed for support {bc!r}")
        score, random_score = _line_score(
            bc, [e.frequency_hz for e in elastic], lines, "computed", [e.family for e in elastic],
            [e.harmonic for e in elastic], [e.index for e in elastic])
        scores.append(score)
        random_scores.append(random_score)
    paper_scores = []
    if paper_table is not None:
        for bc in supports:
            if bc in paper_table:
                paper_scores.append(line_score(bc, list(paper_table[bc]), lines_hz, "paper"))
    ranked = sorted(scores, key=lambda s: s.score)
    best = ranked[0]
    agrees = best.support == paper_claim_support
    best_p = float(np.mean(np.min(random_scores, axis=0) <= best.score + 1e-12))
    significant = best.score < 1 and best_p < 0.05
    chosen = f"p = {best_p:.2f} for the best of {len(scores)} supports"
    ranking = ", ".join(f"{s.support} {s.score:.2f} (p = {s.p_value:.2f})" for s in ranked)
    text = (
        f"Score of each computed spectrum (mean log distance of the {len(lines_hz)} lines to the "
        f"nearest mode over its chance value; < 1 = closer than chance; p = chance that random "
        f"lines sit as close): {ranking}. "
    )
    if agrees:
        text += f"{paper_claim_support} ranks first, as the paper claims"
    else:
        order = [s.support for s in ranked]
        rank = str(order.index(paper_claim_support) + 1) if paper_claim_support in order else "—"
        text += (f"{best.support} ranks first, not {paper_claim_support} as the paper claims "
                 f"({paper_claim_support} ranks {rank})")
    if significant:
        text += f", and its match is better than chance ({chosen})."
    else:
        text += (f"; but {'no' if best.score >= 1 else 'not even the best'} spectrum matches the "
                 f"lines significantly better than chance ({chosen}), so this "
                 "model gives no evidence for (or against) the paper's claim.")
    if paper_scores:
        pranked = sorted(paper_scores, key=lambda s: s.score)
        text += (
            " Scored the same way, the paper's own Table 2 columns rank: "
            + ", ".join(f"{s.support} {s.score:.2f} (p = {s.p_value:.2f})" for s in pranked) + "."
        )
    return LinesVerdict(scores + paper_scores, best.support, paper_claim_support, agrees,
                        significant, text, best_p)
