"""Statistics of a finished sweep (computing) and its ``summary.md`` (presenting).

:func:`analyse` gives a :class:`SweepSummary`: per output column the count, mean, sample standard
deviation, min, 5/50/95 % percentiles and max; for Monte Carlo also the sensitivities of every
output to every sampled key from a least-squares linear fit y = y0 + sum_j beta_j x_j, reported as
the change of y for a one-standard-deviation change of x_j (beta_j sd(x_j), the bar of the tornado
chart) and as the standardised coefficient beta_j sd(x_j) / sd(y), with the fit's R^2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .spec import SweepSpec

__all__ = ["ColumnStats", "Sensitivity", "SweepSummary", "analyse", "summary_markdown", "unit_of"]

_UNITS = (("_kg_m3", "kg/m^3"), ("_hz", "Hz"), ("_db", "dB"), ("_kg", "kg"), ("_mm", "mm"),
          ("_gpa", "GPa"), ("_m", "m"), ("_s", "s"), ("_n", "N"))


def unit_of(name: str) -> str:
    """The unit a config key or output column names by its suffix ("" if none: dimensionless)."""
    for suffix, unit in _UNITS:
        if name.endswith(suffix):
            return unit
    return ""


@dataclass(frozen=True)
class ColumnStats:
    """Statistics of one output column over the samples that have it (None: no value)."""

    column: str
    count: int
    mean: float | None
    sd: float | None
    min: float | None
    p5: float | None
    p50: float | None
    p95: float | None
    max: float | None


@dataclass(frozen=True)
class Sensitivity:
    """Linear sensitivities of one output to the sampled keys (Monte Carlo)."""

    column: str
    per_sd: dict[str, float]
    standardised: dict[str, float]
    r2: float | None


@dataclass
class SweepSummary:
    """What ``summary.md`` and the figures show."""

    spec: SweepSpec
    total: int
    done: int
    failed: int
    keys: tuple[str, ...]
    inputs: dict[str, np.ndarray]
    columns: dict[str, np.ndarray]
    stats: list[ColumnStats] = field(default_factory=list)
    sensitivities: list[Sensitivity] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON (no NaN: missing statistics are null)."""
        return {"spec": self.spec.to_dict(), "total": self.total, "done": self.done,
                "failed": self.failed, "statistics": [s.__dict__ for s in self.stats],
                "sensitivities": [s.__dict__ for s in self.sensitivities]}


def _stats(column: str, y: np.ndarray) -> ColumnStats:
    y = y[np.isfinite(y)]
    if y.size == 0:
        return ColumnStats(column, 0, *([None] * 7))
    p5, p50, p95 = (float(v) for v in np.percentile(y, [5, 50, 95]))
    return ColumnStats(column, int(y.size), float(y.mean()),
                       float(y.std(ddof=1)) if y.size > 1 else None, float(y.min()), p5, p50, p95,
                       float(y.max()))


def _sensitivity(column: str, y: np.ndarray, inputs: dict[str, np.ndarray]) -> Sensitivity:
    ok = np.isfinite(y)
    keys = list(inputs)
    X = np.column_stack([inputs[k][ok] for k in keys]) if keys else np.zeros((ok.sum(), 0))
    y = y[ok]
    if y.size < len(keys) + 2:
        return Sensitivity(column, {}, {}, None)
    A = np.column_stack([np.ones(y.size), X])
    beta, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ beta
    sy = float(y.std(ddof=1))
    sx = X.std(axis=0, ddof=1)
    per_sd = {k: float(b * s) for k, b, s in zip(keys, beta[1:], sx)}
    std = {k: (v / sy if sy > 0 else 0.0) for k, v in per_sd.items()}
    ss = float(((y - y.mean()) ** 2).sum())
    return Sensitivity(column, per_sd, std, 1 - float(resid @ resid) / ss if ss > 0 else None)


def analyse(spec: SweepSpec, points: Sequence[Any], records: dict[str, dict[str, Any]]) -> SweepSummary:
    """Statistics (and, for Monte Carlo, sensitivities) of the finished samples."""
    done = [p for p in points if p.hash in records]
    ok = [p for p in done if not records[p.hash].get("error")]
    names: dict[str, None] = {}
    for p in ok:
        names.update(dict.fromkeys(records[p.hash]["outputs"]))
    nan = float("nan")
    columns = {c: np.array([nan if records[p.hash]["outputs"].get(c) is None
                            else float(records[p.hash]["outputs"][c]) for p in ok]) for c in names}
    inputs = {}
    for k in spec.keys:
        vals = [p.values[k] for p in ok]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            inputs[k] = np.array(vals, dtype=float)
    summary = SweepSummary(spec, len(points), len(done), len(done) - len(ok), spec.keys, inputs,
                           columns)
    summary.stats = [_stats(c, y) for c, y in columns.items()]
    if spec.kind == "monte-carlo":
        summary.sensitivities = [_sensitivity(c, y, inputs) for c, y in columns.items()]
    return summary


def _f(v: float | None, digits: int = 6) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}g}"


def summary_markdown(summary: SweepSummary, figures: Sequence[tuple[str, str]] = ()) -> str:
    """``summary.md``: the spec, counts, the statistics table, sensitivities, figures."""
    lines = ["# cavityrom sweep", "", f"- {summary.spec.describe()}",
             f"- outputs: {', '.join(summary.spec.outputs)}",
             f"- samples done: {summary.done} of {summary.total}"
             + (f" ({summary.failed} failed: see the `error` column of sweep.csv)" if summary.failed else ""),
             "", "## Statistics", "",
             "| output | unit | n | mean | sd | min | p5 | median | p95 | max |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary.stats:
        lines.append(f"| {s.column} | {unit_of(s.column) or '-'} | {s.count} | {_f(s.mean)} | "
                     f"{_f(s.sd, 4)} | {_f(s.min)} | {_f(s.p5)} | {_f(s.p50)} | {_f(s.p95)} | "
                     f"{_f(s.max)} |")
    if summary.sensitivities:
        keys = list(summary.inputs)
        lines += ["", "## Sensitivities", "",
                  "Change of each output for +1 standard deviation of each sampled key (linear "
                  "least-squares fit over the samples; in brackets the standardised coefficient "
                  "beta_j sd(x_j) / sd(y)); R^2 of the fit.", "",
                  "| output | " + " | ".join(keys) + " | R^2 |",
                  "|---|" + "---|" * (len(keys) + 1)]
        for s in summary.sensitivities:
            cells = [f"{_f(s.per_sd.get(k), 4)} ({_f(s.standardised.get(k), 3)})" for k in keys]
            lines.append(f"| {s.column} | " + " | ".join(cells) + f" | {_f(s.r2, 4)} |")
    lines += [""]
    for caption, name in figures:
        lines += [f"{caption}", "", f"![{caption}]({name})", ""]
    lines += ["Files: sweep.csv (one row per sample), sweep.json (the spec and the points), "
              "summary.json, samples/<hash>.json (one per sample, with its whole config).", ""]
    return "\n".join(lines)
