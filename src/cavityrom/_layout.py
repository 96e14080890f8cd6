"""Fixed figure margins, in inches, and the rc settings every figure is made under.

The figures of every stage have a known layout, so their margins are set once instead of by
``tight_layout``, which measured a quarter to a half of their drawing time (every tick label is
laid out twice). For the same reason titles sit at a fixed height (:data:`FIGURE_RC`, applied by
:func:`styled`): with matplotlib's default ``axes.titley = None`` every draw measures the tick
labels of each titled axes to lift the title over them (5.8 of the 22 s of drawing in a profiled
``cavityrom run``), although no cavityrom figure has tick labels above its axes.

Figures are :class:`matplotlib.figure.Figure` objects made without pyplot (:func:`subplots`,
:func:`figure`): the library never switches the caller's backend nor registers a figure with
pyplot, so a notebook's own plots stay inline and nothing needs closing.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["fixed_margins", "styled", "subplots", "figure", "FIGURE_RC"]

#: rc settings under which every cavityrom figure is made (see the module docstring)
FIGURE_RC = {"axes.titley": 1.0}

_F = TypeVar("_F", bound=Callable)
#: keywords of :func:`matplotlib.pyplot.subplots` that belong to the figure, not to its axes grid
_FIGURE_KEYWORDS = ("figsize", "dpi", "layout", "constrained_layout", "tight_layout", "facecolor")


def styled(fn: _F) -> _F:
    """Decorator: run a figure function under :data:`FIGURE_RC` (its axes are made with it)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        import matplotlib

        with matplotlib.rc_context(FIGURE_RC):
            return fn(*args, **kwargs)
    return wrapper  # type: ignore[return-value]


def fixed_margins(fig, left: float = 0.9, right: float = 0.2, bottom: float = 0.6,
                  top: float = 0.4, rows: int = 1, cols: int = 1, hgap: float = 0.0,
                  wgap: float = 0.0) -> None:
    """Place the axes grid of ``fig`` with the given margins and gaps between axes (inches).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    left, right, bottom, top : float
        Margins from the figure edges to the axes grid, in inches (room for tick labels,
        axis labels and titles).
    rows, cols : int
        Shape of the axes grid (for the gaps).
    hgap, wgap : float
        Vertical and horizontal space between neighbouring axes, in inches.
    """
    w, h = fig.get_size_inches()
    axes_h = (h - bottom - top - hgap * (rows - 1)) / rows
    axes_w = (w - left - right - wgap * (cols - 1)) / cols
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        hspace=hgap / max(axes_h, 1e-3), wspace=wgap / max(axes_w, 1e-3))


def figure(**kwargs: Any) -> Any:
    """A :class:`matplotlib.figure.Figure` made without pyplot (its keywords: ``figsize``, ...)."""
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def subplots(nrows: int = 1, ncols: int = 1, **kwargs: Any) -> tuple[Any, Any]:
    """``(fig, axes)`` as :func:`matplotlib.pyplot.subplots` returns them, made without pyplot
    and under :data:`FIGURE_RC`."""
    import matplotlib

    fig_kw = {k: kwargs.pop(k) for k in _FIGURE_KEYWORDS if k in kwargs}
    with matplotlib.rc_context(FIGURE_RC):
        fig = figure(**fig_kw)
        return fig, fig.subplots(nrows, ncols, **kwargs)
