"""The comparison artifact: Table 2 matched to computed modes, the 3-D listing, the lines verdict.

Examples
--------
>>> from types import SimpleNamespace as M
>>> modes = [M(bc="fixed-free", harmonic=1, index=i, frequency_hz=f, family="bending")
...          for i, f in enumerate([9.0, 60.0, 160.0])]
>>> modes += [M(bc="fixed-free", harmonic=0, index=i, frequency_hz=f, family=fam)
...           for i, (f, fam) in enumerate([(110.0, "torsional"), (300.0, "longitudinal")])]
>>> cmp = compare_table2(modes, supports=("fixed-free",), fmax_hz=400.0)
>>> [(r.paper_hz, r.computed_hz) for r in cmp.rows][:3]
[(8.64908, 9.0), (8.81699, 9.0), (56.8637, 60.0)]
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .._io import read_json, write_json, write_text
from ..errors import InputError
from ..paper import MEASURED_LINES_HZ, PAPER_CITATION, PAPER_TABLE2_HZ, check_supports, table2_max_hz
from .lines import LineMatch, LinesVerdict, SupportLineScore, lines_verdict
from .listing import ListedMode, listing_3d
from .matching import Table2Row, match_table2
from .sensitivity import SensitivityRow

__all__ = ["Table2Comparison", "compare_table2", "default_fmax_hz", "COMPARISON_SCHEMA"]

COMPARISON_SCHEMA = "cavityrom.table2/1"


def default_fmax_hz() -> float:
    """Upper end of the comparison: 10 % above the table's largest entry (342.29 Hz)."""
    return 1.1 * table2_max_hz()


@dataclass
class Table2Comparison:
    """Computed modes against the paper's Table 2 and the measured lines.

    Attributes
    ----------
    rows : list of Table2Row
        One per paper entry (24 for the four supports), one-to-one per support.
    listings : dict
        Support -> the 3-D style listing (each n >= 1 mode twice, rigid modes as zeros) up to
        ``fmax_hz``.
    verdict : LinesVerdict
        Nearest mode per measured line and support, scores, the verdict on the paper's claim.
    fmax_hz : float
        Upper end of the comparison band.
    sensitivity : list of SensitivityRow
        Optional d(ln f)/d(ln p) table (empty if not computed).
    assumptions : dict
        What the model is (geometry, material, mesh, supports); shown next to the numbers.
    timings : dict
        Step -> seconds of the computation (information).
    """

    rows: list[Table2Row]
    listings: dict[str, list[ListedMode]]
    verdict: LinesVerdict
    fmax_hz: float
    sensitivity: list[SensitivityRow] = field(default_factory=list)
    assumptions: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def supports(self) -> list[str]:
        return list(self.listings)

    def rows_of(self, support: str) -> list[Table2Row]:
        return [r for r in self.rows if r.support == support]

    def scores(self, source: str = "computed") -> list[SupportLineScore]:
        return [s for s in self.verdict.scores if s.source == source]

    # ------------------------------------------------------------------ files
    def table2_csv(self) -> str:
        """``table2.csv``: support, paper_mode, paper_hz, computed_hz, family, harmonic,
        relative_difference (empty cells for an unmatched entry)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(Table2Row.CSV_COLUMNS)
        for r in self.rows:
            unmatched = math.isnan(r.computed_hz)
            w.writerow([
                r.support, r.paper_mode, repr(r.paper_hz),
                "" if unmatched else repr(r.computed_hz), r.family,
                "" if unmatched else r.harmonic,
                "" if unmatched else repr(r.relative_difference),
            ])
        return buf.getvalue()

    def listing_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["support", "rank", "frequency_hz", "family", "harmonic", "index", "copy"])
        for bc, listing in self.listings.items():
            for k, e in enumerate(listing, start=1):
                w.writerow([bc, k, repr(e.frequency_hz), e.family, e.harmonic, e.index, e.copy])
        return buf.getvalue()

    def lines_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["support", "source", "line_hz", "nearest_hz", "distance_hz",
                    "relative_distance", "family", "harmonic"])
        for s in self.verdict.scores:
            for m in s.matches:
                w.writerow([s.support, s.source, m.line_hz, repr(m.nearest_hz), repr(m.distance_hz),
                            repr(m.relative_distance), m.family, m.harmonic if m.harmonic >= 0 else ""])
        return buf.getvalue()

    def sensitivity_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(SensitivityRow.CSV_COLUMNS)
        for r in self.sensitivity:
            w.writerow([getattr(r, c) for c in SensitivityRow.CSV_COLUMNS])
        return buf.getvalue()

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": COMPARISON_SCHEMA,
            "reference": PAPER_CITATION,
            "fmax_hz": self.fmax_hz,
            "assumptions": self.assumptions,
            "rows": [{k: (None if isinstance(v, float) and math.isnan(v) else v)
                      for k, v in asdict(r).items()} for r in self.rows],
            "listings": {bc: [asdict(e) for e in v] for bc, v in self.listings.items()},
            "lines": {
                "best_support": self.verdict.best_support,
                "paper_claim_support": self.verdict.paper_claim_support,
                "agrees_with_paper": self.verdict.agrees_with_paper,
                "better_than_chance": self.verdict.better_than_chance,
                "best_p_value": self.verdict.best_p_value,
                "text": self.verdict.text,
                "scores": [asdict(s) for s in self.verdict.scores],
            },
            "sensitivity": [asdict(r) for r in self.sensitivity],
            "timings_s": self.timings,
        }

    def save(self, out: str | Path) -> list[Path]:
        """Write ``table2.json``, ``table2.csv``, ``listing.csv``, ``lines.csv`` (and
        ``sensitivity.csv`` if computed) into ``out``; returns the paths."""
        out = Path(out)
        paths = [
            write_json(out / "table2.json", self.to_dict()),
            write_text(out / "table2.csv", self.table2_csv()),
            write_text(out / "listing.csv", self.listing_csv()),
            write_text(out / "lines.csv", self.lines_csv()),
        ]
        if self.sensitivity:
            paths.append(write_text(out / "sensitivity.csv", self.sensitivity_csv()))
        return paths

    @classmethod
    def load(cls, path: str | Path) -> "Table2Comparison":
        """Read ``table2.json`` (a file or the folder holding it)."""
        path = Path(path)
        if path.is_dir():
            path = path / "table2.json"
        data = read_json(path)
        if data.get("schema") != COMPARISON_SCHEMA:
            raise InputError(str(path), f"is not a {COMPARISON_SCHEMA} file")
        try:
            lines = data["lines"]
            scores = [
                SupportLineScore(**{**s, "matches": [LineMatch(**m) for m in s["matches"]]})
                for s in lines["scores"]
            ]
            verdict = LinesVerdict(scores, lines["best_support"], lines["paper_claim_support"],
                                   lines["agrees_with_paper"], lines["better_than_chance"],
                                   lines["text"], lines.get("best_p_value", math.nan))
            return cls(
                rows=[Table2Row(**{k: (math.nan if v is None else v) for k, v in r.items()})
                      for r in data["rows"]],
                listings={bc: [ListedMode(**e) for e in v] for bc, v in data["listings"].items()},
                verdict=verdict,
                fmax_hz=float(data["fmax_hz"]),
                sensitivity=[SensitivityRow(**r) for r in data["sensitivity"]],
                assumptions=data.get("assumptions", {}),
                timings=dict(data.get("timings_s", {})),
            )
        except (KeyError, TypeError) as exc:
            raise InputError(str(path), f"is missing or has a malformed field: {exc}") from None


def compare_table2(
    modes: Iterable[Any],
    supports: Sequence[str] = tuple(PAPER_TABLE2_HZ),
    fmax_hz: float | None = None,
    lines_hz: Sequence[float] = MEASURED_LINES_HZ,
    assumptions: dict[str, Any] | None = None,
) -> Table2Comparison:
    """Compare computed modes with Table 2 and the measured lines.

    Parameters
    ----------
    modes : iterable of Mode
        ``ModalResult.modes`` (all supports); must reach ``fmax_hz`` for each support and
        harmonic for the listing to be complete.
    supports : sequence of str
        Table 2 columns to compare.
    fmax_hz : float, optional
        Upper end of listing and candidates (default :func:`default_fmax_hz`, 376.5 Hz).
    lines_hz : sequence of float
        Measured lines (default: the paper's seven).
    assumptions : dict, optional
        Model description carried into the report.
    """
    modes = list(modes)
    fmax = default_fmax_hz() if fmax_hz is None else float(fmax_hz)
    for bc in check_supports(supports):
        if not any(m.bc == bc for m in modes):
            raise InputError("modes", f"no computed mode for support {bc!r}")
    rows = match_table2(modes, supports, fmax)
    listings = {bc: [e for e in listing_3d(modes, bc) if e.frequency_hz <= fmax] for bc in supports}
    verdict = lines_verdict(modes, supports, lines_hz, PAPER_TABLE2_HZ)
    return Table2Comparison(rows, listings, verdict, fmax, [], dict(assumptions or {}))
