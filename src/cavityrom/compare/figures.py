"""Figures of the comparison: ``table2.png`` and ``lines.png`` (matplotlib, without pyplot)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from .._io import save_figure
from .._layout import fixed_margins, styled, subplots
from ..paper import MEASURED_LINES_HZ, PAPER_COLUMN
from .comparison import Table2Comparison
from .listing import distinct_elastic

__all__ = ["FAMILY_STYLE", "plot_table2", "plot_lines"]

#: family -> (colour, marker)
FAMILY_STYLE = {
    "longitudinal": ("tab:red", "s"),
    "torsional": ("tab:green", "^"),
    "bending": ("tab:blue", "o"),
    "shell": ("tab:purple", "D"),
    "rigid": ("0.5", "x"),
}


def _style(family: str) -> tuple[str, str]:
    return FAMILY_STYLE.get(family, ("k", "."))


def _band(cmp: Table2Comparison) -> tuple[float, float]:
    lows = [e.frequency_hz for v in cmp.listings.values() for e in v if e.frequency_hz > 0]
    lows += [r.paper_hz for r in cmp.rows if r.paper_hz > 0]
    highs = [cmp.fmax_hz] + [r.computed_hz for r in cmp.rows if np.isfinite(r.computed_hz)]
    return 0.8 * min(lows + list(MEASURED_LINES_HZ)), 1.05 * max(highs)


@styled
def plot_table2(cmp: Table2Comparison, path: str | Path) -> Path:
    """Per support: the paper's entries (top row) and the computed 3-D listing (bottom row) on a
    log-frequency axis, computed modes marked by family, each paper entry joined to the mode
    assigned to it. Paper zeros and rigid modes are counted in the corner."""
    supports = cmp.supports
    fig, axes = subplots(len(supports), 1, figsize=(10, 1.9 * len(supports) + 0.8),
                             sharex=True, squeeze=False)
    lo, hi = _band(cmp)
    used = set()
    for ax, bc in zip(axes[:, 0], supports):
        for r in cmp.rows_of(bc):
            if r.paper_hz > 0:
                ax.plot(r.paper_hz, 1.0, "k|", ms=14, mew=2)
                if not np.isnan(r.computed_hz) and r.computed_hz > 0:
                    ax.plot([r.paper_hz, r.computed_hz], [1.0, 0.0], color="0.6", lw=0.8, zorder=0)
        listed = {(e.harmonic, e.index) for e in cmp.listings[bc]}
        marks = [(e.frequency_hz, e.family, e.harmonic) for e in distinct_elastic(cmp.listings[bc])]
        # and the assigned modes above fmax (a column that ran short of candidates below it)
        marks += [(r.computed_hz, r.family, r.harmonic) for r in cmp.rows_of(bc)
                  if r.family and r.family != "rigid" and (r.harmonic, r.index) not in listed]
        for f, family, harmonic in marks:
            c, mk = _style(family)
            label = family if family not in used else None
            used.add(family)
            ax.plot(f, 0.0, mk, color=c, ms=7, mfc="none" if harmonic == 0 else c, label=label)
        n_zero = sum(r.paper_hz == 0 for r in cmp.rows_of(bc))
        n_rigid = sum(e.is_rigid for e in cmp.listings[bc])
        ax.text(0.005, 0.5, f"paper zeros: {n_zero}\nrigid (3-D): {n_rigid}", transform=ax.transAxes,
                fontsize=7, va="center")
        ax.set_xscale("log")
        ax.set_xlim(lo, hi)
        ax.set_ylim(-0.6, 1.6)
        ax.set_yticks([0, 1], ["computed", "paper"])
        ax.set_title(f"{bc} (paper: {PAPER_COLUMN.get(bc, bc)})", fontsize=9, loc="left")
        ax.grid(True, which="both", axis="x", alpha=0.3)
    axes[-1, 0].set_xlabel("frequency (Hz)")
    fig.suptitle("Table 2: paper (ANSYS, black) vs computed modes, joined by the one-to-one "
                 "assignment", x=0.01, ha="left", fontsize=10)
    # fixed margins (inches) instead of tight_layout, which took half of this figure's time;
    # the top one holds the title and the legend
    fixed_margins(fig, left=0.9, right=0.2, bottom=0.55, top=0.09 * fig.get_figheight() + 0.2,
                  rows=len(supports), hgap=0.35)
    fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.96), fontsize=8, ncol=max(1, len(used)),
               frameon=False, title="computed family (filled: n = 1, a 3-D pair; open: n = 0)",
               title_fontsize=8)
    return save_figure(fig, path)


@styled
def plot_lines(cmp: Table2Comparison, path: str | Path) -> Path:
    """The measured microphonic lines (dashed) over the computed spectra of each support,
    elastic modes marked by family, with the line score of each support."""
    supports = cmp.supports
    scores = {s.support: s for s in cmp.scores("computed")}
    fig, axes = subplots(len(supports), 1, figsize=(10, 1.6 * len(supports) + 0.8),
                             sharex=True, squeeze=False)
    lo, hi = _band(cmp)
    used = set()
    for ax, bc in zip(axes[:, 0], supports):
        for line in MEASURED_LINES_HZ:
            ax.axvline(line, color="k", ls="--", lw=1.0, alpha=0.7)
        for e in distinct_elastic(cmp.listings[bc]):
            c, mk = _style(e.family)
            label = e.family if e.family not in used else None
            used.add(e.family)
            ax.vlines(e.frequency_hz, 0, 1, color=c, lw=2, label=label)
        s = scores.get(bc)
        if s is not None:
            ax.set_title(f"score {s.score:.2f}, {s.close_lines}/{len(s.matches)} lines within 5 %",
                         loc="right", fontsize=8)
        ax.set_xscale("log")
        ax.set_xlim(lo, hi)
        ax.set_ylim(0, 1.1)
        ax.set_yticks([])
        ax.set_ylabel(bc, fontsize=8)
        ax.grid(True, which="both", axis="x", alpha=0.3)
    axes[-1, 0].set_xlabel("frequency (Hz)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    for ax in axes[1:, 0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    handles.append(Line2D([], [], color="k", ls="--"))
    labels.append("measured line (TRIUMF)")
    fig.suptitle("Measured microphonic lines over the computed spectra (score: < 1 = closer than chance)",
                 x=0.01, ha="left", fontsize=10)
    fixed_margins(fig, left=0.55, right=0.2, bottom=0.55, top=0.10 * fig.get_figheight() + 0.2,
                  rows=len(supports), hgap=0.3)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.955), fontsize=8,
               ncol=len(labels), frameon=False)
    return save_figure(fig, path)


