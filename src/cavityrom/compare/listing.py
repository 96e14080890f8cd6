"""The computed modes listed as a 3-D code (ANSYS) lists them.

A Fourier-harmonic mode with n >= 1 is a pair of 3-D modes of equal frequency (the cos nθ and
sin nθ planes; docs/design.md, "Fourier harmonic n"), so a 3-D listing shows it twice, which is why
Table 2 of the paper holds near-equal pairs such as 8.649 / 8.817 Hz (two bending planes that a
slightly non-axisymmetric 3-D model splits). Rigid-body modes are listed as zeros. The listing
of one support is sorted by frequency.

Examples
--------
>>> from types import SimpleNamespace as M
>>> modes = [M(bc="free-free", harmonic=0, index=0, frequency_hz=1e-5, family="rigid"),
...          M(bc="free-free", harmonic=1, index=0, frequency_hz=50.0, family="bending"),
...          M(bc="free-free", harmonic=0, index=1, frequency_hz=70.0, family="torsional")]
>>> [(m.frequency_hz, m.copy) for m in listing_3d(modes, "free-free")]
[(0.0, 0), (50.0, 0), (50.0, 1), (70.0, 0)]
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

__all__ = ["ListedMode", "listing_3d", "copies_3d", "distinct_elastic"]


@dataclass(frozen=True)
class ListedMode:
    """One entry of a 3-D style mode listing.

    Attributes
    ----------
    bc, harmonic, index, family
        As in :class:`cavityrom.fem.Mode` (``index`` counts the modes of one (bc, harmonic)).
    copy : int
        0 for the first 3-D copy, 1 for the second plane of an n >= 1 pair.
    frequency_hz : float
        The computed frequency; exactly 0 for a rigid-body mode.
    """

    bc: str
    harmonic: int
    index: int
    copy: int
    frequency_hz: float
    family: str

    @property
    def is_rigid(self) -> bool:
        return self.family == "rigid"


def copies_3d(harmonic: int) -> int:
    """How often a 3-D code lists a mode of Fourier harmonic ``harmonic`` (1 for n = 0, else 2)."""
    return 1 if harmonic == 0 else 2


def listing_3d(modes: Iterable[Any], bc: str) -> list[ListedMode]:
    """List the modes of support ``bc`` as a 3-D code would.

    Parameters
    ----------
    modes : iterable of Mode
        Mode records (``bc``, ``harmonic``, ``index``, ``frequency_hz``, ``family``), e.g.
        ``ModalResult.modes``; modes of other supports are skipped.
    bc : str
        Support name.

    Returns
    -------
    list of ListedMode
        Sorted by frequency (rigid modes first, as zeros), then by harmonic, index and copy.
    """
    out = []
    for m in modes:
        if m.bc != bc:
            continue
        f = 0.0 if m.family == "rigid" else float(m.frequency_hz)
        for copy in range(copies_3d(int(m.harmonic))):
            out.append(ListedMode(bc, int(m.harmonic), int(m.index), copy, f, str(m.family)))
    out.sort(key=lambda e: (e.frequency_hz, e.harmonic, e.index, e.copy))
    return out


def distinct_elastic(listing: Iterable[ListedMode]) -> list[ListedMode]:
    """The elastic entries of a listing, one per computed mode (the first 3-D copy)."""
    return [e for e in listing if not e.is_rigid and e.copy == 0]
