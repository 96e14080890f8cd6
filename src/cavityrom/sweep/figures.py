"""Figures of a sweep, from a :class:`~cavityrom.sweep.summary.SweepSummary`.

Grid: for each varied key, every output against it (one panel per output; one line per
combination of the other varied keys). Monte Carlo: a histogram per output with its mean, +-1 sd
and the 5/95 % percentiles; a tornado chart per output of the change for +-1 sd of each sampled key.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._io import save_figure
from .._layout import styled, subplots
from .summary import SweepSummary, unit_of

__all__ = ["write_figures", "MAX_PANELS"]

#: output panels per figure (the first ones, in column order)
MAX_PANELS = 16


def _label(name: str) -> str:
    unit = unit_of(name)
    return f"{name} ({unit})" if unit else f"{name} (-)"


@styled
def _grid(n: int, figsize_per=(3.6, 2.8)):
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    fig, axes = subplots(rows, cols, figsize=(figsize_per[0] * cols, figsize_per[1] * rows),
                             squeeze=False, layout="constrained")
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:n])


def _vs_key(summary: SweepSummary, key: str, path: Path) -> Path:
    cols = [c for c, y in summary.columns.items() if np.isfinite(y).any()][:MAX_PANELS]
    x = summary.inputs[key]
    others = [k for k in summary.inputs if k != key]
    groups = sorted({tuple(summary.inputs[k][i] for k in others) for i in range(x.size)})
    fig, axes = _grid(max(len(cols), 1))
    for ax, c in zip(axes, cols):
        y = summary.columns[c]
        for g in groups[:8]:
            sel = np.array([tuple(summary.inputs[k][i] for k in others) == g for i in range(x.size)])
            order = np.argsort(x[sel])
            label = ", ".join(f"{k.split('.')[-1]}={v:g}" for k, v in zip(others, g)) or None
            ax.plot(x[sel][order], y[sel][order], "o-", ms=3, label=label)
        ax.set_xlabel(_label(key))
        ax.set_ylabel(_label(c))
        ax.grid(alpha=0.3)
    if others and cols:
        axes[0].legend(fontsize=6)
    fig.suptitle(f"Outputs against {key}")
    return save_figure(fig, path)


def _histograms(summary: SweepSummary, path: Path) -> Path:
    stats = [s for s in summary.stats if s.count > 0][:MAX_PANELS]
    fig, axes = _grid(max(len(stats), 1))
    for ax, s in zip(axes, stats):
        y = summary.columns[s.column]
        y = y[np.isfinite(y)]
        ax.hist(y, bins=max(5, min(30, int(np.sqrt(y.size)) + 1)), color="0.7", edgecolor="0.3")
        ax.axvline(s.mean, color="C0", label=f"mean {s.mean:.5g}")
        if s.sd is not None:
            for v in (s.mean - s.sd, s.mean + s.sd):
                ax.axvline(v, color="C0", ls=":", label=None)
        ax.axvline(s.p5, color="C3", ls="--", label=f"p5/p95 {s.p5:.5g}/{s.p95:.5g}")
        ax.axvline(s.p95, color="C3", ls="--")
        ax.set_title(f"sd {s.sd:.3g}" if s.sd is not None else "", fontsize=8)
        ax.set_xlabel(_label(s.column))
        ax.set_ylabel("samples")
        ax.legend(fontsize=6)
    fig.suptitle("Monte Carlo: output distributions (dotted: mean +- 1 sd)")
    return save_figure(fig, path)


def _tornado(summary: SweepSummary, path: Path) -> Path:
    sens = [s for s in summary.sensitivities if s.per_sd][:MAX_PANELS]
    fig, axes = _grid(max(len(sens), 1))
    for ax, s in zip(axes, sens):
        items = sorted(s.per_sd.items(), key=lambda kv: abs(kv[1]))
        pos = np.arange(len(items))
        v = np.array([val for _, val in items])
        ax.barh(pos, v, color="C0", label="+1 sd")
        ax.barh(pos, -v, color="C1", label="-1 sd")
        ax.set_yticks(pos, [k.split(".")[-1] for k, _ in items], fontsize=7)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel(f"change of {_label(s.column)}")
        ax.set_title(f"R^2 = {s.r2:.3f}" if s.r2 is not None else "", fontsize=8)
    if sens:
        axes[0].legend(fontsize=6)
    fig.suptitle("Sensitivities: change of each output for +-1 sd of each sampled key")
    return save_figure(fig, path)


def write_figures(summary: SweepSummary, folder: str | Path) -> list[tuple[str, str]]:
    """Write the figures into ``folder``; returns (caption, file name) of each."""
    folder = Path(folder)
    out: list[tuple[str, str]] = []
    if not summary.columns or summary.done - summary.failed == 0:
        return out
    if summary.spec.kind == "grid":
        for key in summary.inputs:
            name = f"vs_{key.replace('.', '_')}.png"
            _vs_key(summary, key, folder / name)
            out.append((f"Every output against {key}", name))
    else:
        _histograms(summary, folder / "histograms.png")
        out.append(("Distributions of the outputs: mean, +-1 sd, 5 and 95 % percentiles",
                    "histograms.png"))
        if any(s.per_sd for s in summary.sensitivities):
            _tornado(summary, folder / "tornado.png")
            out.append(("Tornado chart: change of each output for +-1 sd of each sampled key",
                        "tornado.png"))
    return out


