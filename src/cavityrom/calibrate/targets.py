"""Calibration targets: measured or reference frequencies, from a CSV file or the paper's Table 2.

CSV columns (header row required): ``support``, ``frequency_hz`` and optionally ``family``,
``harmonic``, ``weight``. A target with both ``family`` and ``harmonic`` is *tied*: the k-th
lowest tied target of a (support, family, harmonic) group is the k-th lowest distinct elastic
mode of that family and harmonic of the axisymmetric model (an n >= 1 pair once: its two 3-D
copies share one frequency; for a measured split pair give the mean, or leave both untied,
where the 3-D listing offers the two copies). A target without
them is *untied*: it is assigned to a computed mode by the compare stage's one-to-one assignment
(:func:`cavityrom.compare.matching.assign_one_to_one`), redone at every iteration. ``weight``
(default 1) multiplies the squared log residual of the target.

Examples
--------
>>> ts = parse_targets("support,frequency_hz\\nfixed-free,56.9\\n", "t.csv")
>>> ts[0].support, ts[0].frequency_hz, ts[0].tied
('fixed-free', 56.9, False)
>>> len(table2_targets())
21
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import InputError
from ..paper import PAPER_TABLE2_HZ
from ..supports import SUPPORTS

__all__ = ["Target", "parse_targets", "read_targets", "table2_targets", "check_targets",
           "TARGET_COLUMNS", "MAX_TARGETS"]

#: columns a targets file may have (the first two are required)
TARGET_COLUMNS = ("support", "frequency_hz", "family", "harmonic", "weight")
#: more targets than this is not a list of measured frequencies
MAX_TARGETS = 1000


def _harmonic_fits(family: str, n: int) -> bool:
    """Families live in fixed harmonics (:func:`cavityrom.fem.classify.classify`)."""
    if family in ("longitudinal", "torsional"):
        return n == 0
    if family == "bending":
        return n == 1
    return n == 0 or n >= 2  # shell: the n = 0 breathing modes and every n >= 2


@dataclass(frozen=True)
class Target:
    """One target frequency; ``family``/``harmonic`` both set (tied) or both ``None``."""

    support: str
    frequency_hz: float
    family: str | None = None
    harmonic: int | None = None
    weight: float = 1.0

    @property
    def tied(self) -> bool:
        return self.family is not None


def _number(text: str, where: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(where, f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise InputError(where, f"{what} must be finite, got {text!r}")
    return value


def parse_targets(text: str, where: str) -> list[Target]:
    """Targets from the text of a CSV file; ``where`` (the file) names every refusal."""
    rows = list(csv.reader(io.StringIO(text.removeprefix("\ufeff"))))  # a BOM (spreadsheets)
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputError(where, "is empty; expected a header row with the columns "
                                "support,frequency_hz[,family,harmonic,weight] and one row per target")
    header = [c.strip() for c in rows[0]]
    for c in header:
        if c not in TARGET_COLUMNS:
            raise InputError(where, f"unknown column {c!r}; allowed: {', '.join(TARGET_COLUMNS)}")
        if header.count(c) > 1:  # one value per column: a second would silently win
            raise InputError(where, f"the column {c!r} appears {header.count(c)} times in the "
                                    "header; each column once")
    for c in TARGET_COLUMNS[:2]:
        if c not in header:
            raise InputError(where, f"lacks the column {c!r}")
    if len(rows) == 1:
        raise InputError(where, "has a header but no target rows")
    if len(rows) - 1 > MAX_TARGETS:
        raise InputError(where, f"has {len(rows) - 1} targets, at most {MAX_TARGETS}")
    out = []
    for i, raw in enumerate(rows[1:], start=2):
        cell = dict(zip(header, (c.strip() for c in raw)))
        at = f"{where} line {i}"
        if len(raw) != len(header):
            raise InputError(at, f"has {len(raw)} fields, the header {len(header)}")
        if cell["support"] not in SUPPORTS:
            raise InputError(at, f"unknown support {cell['support']!r}; allowed: "
                                 f"{', '.join(SUPPORTS)}")
        f = _number(cell["frequency_hz"], at, "frequency_hz")
        if f <= 0:
            raise InputError(at, f"frequency_hz must be > 0 Hz (log residuals), got {f:g}")
        family = cell.get("family") or None
        harmonic_text = cell.get("harmonic") or ""
        if (family is None) != (harmonic_text == ""):
            raise InputError(at, "give both family and harmonic (a tied target) or neither")
        harmonic = None
        if family is not None:
            from ..fem.classify import FAMILIES

            if family not in FAMILIES[1:]:
                raise InputError(at, f"family must be one of {', '.join(FAMILIES[1:])}, "
                                     f"got {family!r}")
            h = _number(harmonic_text, at, "harmonic")
            if h != int(h) or h < 0:
                raise InputError(at, f"harmonic must be an integer >= 0, got {harmonic_text!r}")
            harmonic = int(h)
            if not _harmonic_fits(family, harmonic):
                raise InputError(at, f"a {family} mode never has harmonic {harmonic} "
                                     "(longitudinal and torsional: 0, bending: 1, shell: 0 or >= 2)")
        w = _number(cell["weight"], at, "weight") if cell.get("weight") else 1.0
        if w <= 0:
            raise InputError(at, f"weight must be > 0, got {w:g}")
        out.append(Target(cell["support"], f, family, harmonic, w))
    return out


def read_targets(path: str) -> list[Target]:
    """Targets of ``--targets``: ``table2`` (the paper) or a CSV file."""
    from ..config import read_text_file

    if path == "table2":
        return table2_targets()
    return parse_targets(read_text_file(path, "--targets"), f"--targets {path}")


def table2_targets(supports: Sequence[str] | None = None) -> list[Target]:
    """The non-zero entries of the paper's Table 2 as untied targets (21 of the 24)."""
    names = tuple(PAPER_TABLE2_HZ) if supports is None else tuple(supports)
    return [Target(bc, f) for bc in names for f in PAPER_TABLE2_HZ[bc] if f > 0]


def check_targets(targets: Sequence[Target], supports: Sequence[str], harmonics: Sequence[int],
                  count: int | None = None, where: str = "--targets") -> None:
    """Refuse targets of a support or a harmonic that the config does not compute, or more
    targets than computed modes.

    Parameters
    ----------
    supports, harmonics, count
        ``modes.supports``, ``modes.harmonics`` and ``modes.count`` of the configuration: a
        support lists ``count`` elastic modes per harmonic, an n >= 1 mode twice (3-D pair).
    """
    if not targets:
        raise InputError(where, "holds no targets")
    for t in targets:
        if t.support not in supports:
            raise InputError(where, f"support {t.support!r} is not computed (modes.supports = "
                                    f"{', '.join(supports)}); add it to modes.supports")
        if t.harmonic is not None and t.harmonic not in harmonics:
            raise InputError(where, f"harmonic {t.harmonic} is not computed (modes.harmonics = "
                                    f"{', '.join(map(str, harmonics))})")
    if count is None:
        return
    listed = sum(count * (1 if n == 0 else 2) for n in set(harmonics))
    for bc in dict.fromkeys(t.support for t in targets):
        k = sum(t.support == bc for t in targets)
        if k > listed:
            raise InputError("modes.count", f"{k} targets of {bc} but only {listed} elastic modes "
                                            f"listed (modes.count = {count} per harmonic); raise "
                                            "modes.count")
    tied: dict[tuple, int] = {}
    for t in targets:
        if t.tied:
            tied[(t.support, t.family, t.harmonic)] = tied.get((t.support, t.family, t.harmonic), 0) + 1
    for (bc, family, n), k in tied.items():
        if k > count:
            raise InputError("modes.count", f"{k} tied {family} n = {n} targets of {bc} but at "
                                            f"most {count} such modes computed "
                                            f"(modes.count = {count}); raise modes.count")
