"""The paper's data (a leaf module, shared by every stage): the paper's Table 2 (ANSYS) and the measured microphonic lines.

Both are transcribed from the paper in the project's ``seed`` folder,

    "Modelling and Control of Longitudinal Vibrations in a Radio Frequency Cavity"
    (TRIUMF nine-cell niobium cavity, ARIEL e-linac), Section 5.1, Table 2
    ("Cavity's modal frequencies (Hz) in the x direction for various boundary conditions"),
    and Section 5, Figure 4 (the microphonic lines measured on the TRIUMF cavity).

The columns follow the *table*, not the prose: the text calls the fixed-free column "Column 5"
and the fixed-fixed column "Column 5" as well, and quotes a mid-fixed sixth mode of 140.107 Hz
that the table gives as 147.42 Hz. The paper's "Free-Mid Fixed" column is this project's
``mid-fixed`` support (docs/design.md).

The table lists the first six modes per support of a 3-D ANSYS model, all families mixed:
near-equal pairs such as 8.649 / 8.817 Hz are bending in two planes, not longitudinal modes,
and the three zeros of the free-free column are rigid-body modes.

Examples
--------
>>> PAPER_TABLE2_HZ["fixed-free"][:2]
(8.64908, 8.81699)
>>> len(paper_entries()), max(e.paper_hz for e in paper_entries())
(24, 342.29)
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from .errors import InputError

__all__ = [
    "PAPER_CITATION",
    "PAPER_TABLE2_HZ",
    "PAPER_COLUMN",
    "MEASURED_LINES_HZ",
    "PaperEntry",
    "paper_entries",
    "table2_max_hz",
    "check_supports",
]

PAPER_CITATION = (
    '"Modelling and Control of Longitudinal Vibrations in a Radio Frequency Cavity", '
    "TRIUMF nine-cell niobium cavity (ARIEL e-linac): Table 2 (ANSYS modal frequencies) and "
    "Section 5 / Figure 4 (measured microphonic lines)"
)

#: Table 2 of the paper, modes 1..6 per support, Hz, in the table's order (not always sorted:
#: fixed-fixed lists 200.68 before 200.47).
PAPER_TABLE2_HZ: dict[str, tuple[float, ...]] = {
    "free-free": (0.0, 0.0, 0.0, 47.396, 49.182, 129.69),
    "fixed-free": (8.64908, 8.81699, 56.8637, 59.1113, 112.567, 153.406),
    "mid-fixed": (19.0875, 19.6901, 40.7481, 46.3741, 127.646, 147.42),
    "fixed-fixed": (82.049, 85.962, 200.68, 200.47, 299.59, 342.29),
}

#: The paper's column heading for each support name of this project.
PAPER_COLUMN: dict[str, str] = {
    "free-free": "Free–Free",
    "fixed-free": "Fixed–Free",
    "mid-fixed": "Free–Mid Fixed",
    "fixed-fixed": "Fixed–Fixed",
}

#: Microphonic lines measured on the TRIUMF nine-cell cavity (paper, Section 5, Figure 4), Hz.
MEASURED_LINES_HZ: tuple[float, ...] = (20.332, 40.698, 46.077, 60.012, 124.664, 137.843, 300.088)


@dataclass(frozen=True)
class PaperEntry:
    """One cell of Table 2: ``support`` (project name), ``paper_mode`` (1..6), ``paper_hz``."""

    support: str
    paper_mode: int
    paper_hz: float


def paper_entries(supports: tuple[str, ...] | None = None) -> list[PaperEntry]:
    """The 24 entries of Table 2 (or those of the given supports), support by support."""
    names = tuple(PAPER_TABLE2_HZ) if supports is None else supports
    return [
        PaperEntry(s, i + 1, f) for s in names for i, f in enumerate(PAPER_TABLE2_HZ[s])
    ]


def table2_max_hz() -> float:
    """The largest frequency in Table 2 (342.29 Hz, fixed-fixed mode 6)."""
    return max(max(v) for v in PAPER_TABLE2_HZ.values())


def check_supports(supports: Iterable[str]) -> list[str]:
    """The support names, each a column of Table 2 (else :class:`InputError` naming ``supports``)."""
    supports = list(supports)
    for bc in supports:
        if bc not in PAPER_TABLE2_HZ:
            raise InputError("supports", f"unknown support {bc!r}; allowed: {', '.join(PAPER_TABLE2_HZ)}")
    return supports
