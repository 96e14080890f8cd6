"""Figures of the rf stage, made from an :class:`~cavityrom.rf.RFResult` (fields at Eacc = 1 MV/m).

Each function draws one figure and writes it as PNG (``save_figure``), with fixed margins
(:func:`~cavityrom._layout.fixed_margins`): the field map |E|, |H| in
the r-z plane, on-axis E_z with the cell boundaries, the surface fields along the wall, and the
passband dispersion plot with the fitted coupled-cell curve.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import save_figure
from .._layout import fixed_margins, subplots
from .result import RFResult

__all__ = ["plot_field_map", "plot_axis_field", "plot_surface_fields", "plot_dispersion",
           "write_figures", "FIGURES"]

#: file names written by :func:`write_figures`
FIGURES = ("field_map.png", "axis_field.png", "surface_fields.png", "dispersion.png")


def plot_field_map(result: RFResult, path: str | Path) -> Path:
    """|E| (MV/m) and |H| (kA/m) of the π mode in the r-z half plane, at Eacc = 1 MV/m."""
    import matplotlib.tri as mtri

    E, H = result.field.node_fields()
    nodes = result.field.mesh.nodes * 1e3
    # corner nodes only (gouraud shading between them): 4x fewer triangles to draw than the
    # mid-side subdivision, the same picture at this resolution
    tri = mtri.Triangulation(nodes[:, 1], nodes[:, 0], result.field.mesh.triangles[:, :3])
    fig, axes = subplots(2, 1, figsize=(11, 4.4), sharex=True)
    for ax, values, label, cmap in ((axes[0], E / 1e6, "|E| (MV/m)", "inferno"),
                                    (axes[1], H / 1e3, "|H| (kA/m)", "viridis")):
        pc = ax.tripcolor(tri, values, shading="gouraud", cmap=cmap, rasterized=True)
        fig.colorbar(pc, ax=ax, label=label, pad=0.01)
        ax.set_aspect("equal")
        ax.set_ylabel("r (mm)")
    axes[1].set_xlabel("z (mm)")
    axes[0].set_title(f"pi mode {result.pi_mode_frequency_hz / 1e6:.4f} MHz, Eacc = 1 MV/m "
                      f"({result.end_closure} end closures)")
    fixed_margins(fig, left=0.7, right=0.1, bottom=0.55, top=0.35, rows=2, hgap=0.25)
    return save_figure(fig, path)


def plot_axis_field(result: RFResult, path: str | Path) -> Path:
    """E_z(0, z) of the π mode (MV/m at Eacc = 1 MV/m) with the iris planes dashed."""
    fig, ax = subplots(figsize=(9, 3.8))
    ax.plot(result.axis.z * 1e3, result.axis.Ez / 1e6, lw=1.2)
    for z in result.iris_planes_m:
        ax.axvline(z * 1e3, color="0.5", ls="--", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("z (mm)")
    ax.set_ylabel("E_z on axis (MV/m)")
    ax.set_title(f"pi mode on axis, Eacc = 1 MV/m; field flatness {100 * result.field_flatness:.1f} % "
                 "(dashed: iris planes)")
    fixed_margins(fig, left=0.75, right=0.2, bottom=0.55, top=0.35)
    return save_figure(fig, path)


def plot_surface_fields(result: RFResult, path: str | Path) -> Path:
    """|E| (MV/m) and B = μ0|H| (mT) on the wall against arc length, at Eacc = 1 MV/m."""
    from .solve import MU0

    w = result.wall
    fig, ax = subplots(figsize=(9, 3.8))
    ax.plot(w.s * 1e3, w.E / 1e6, color="tab:red", lw=1.0, label="|E| (MV/m)")
    ax.set_xlabel("arc length along the wall from the left pipe end (mm)")
    ax.set_ylabel("|E| (MV/m)", color="tab:red")
    ax2 = ax.twinx()
    ax2.plot(w.s * 1e3, MU0 * w.H * 1e3, color="tab:blue", lw=1.0, label="B (mT)")
    ax2.set_ylabel("B = mu0 |H| (mT)", color="tab:blue")
    ax.set_title(f"surface fields at Eacc = 1 MV/m: Epk/Eacc = {result.epk_over_eacc:.3f}, "
                 f"Bpk/Eacc = {result.bpk_over_eacc_mt_per_mv_m:.3f} mT/(MV/m)")
    fixed_margins(fig, left=0.75, right=0.75, bottom=0.55, top=0.35)
    return save_figure(fig, path)


def plot_dispersion(result: RFResult, path: str | Path) -> Path:
    """Passband frequencies against phase advance mπ/N with the fitted dispersion curve."""
    n = result.cells
    phi = np.arange(1, n + 1) / n
    fig, ax = subplots(figsize=(6.4, 4.2))
    ax.plot(phi, result.passband_hz / 1e6, "o", label="computed TM010 modes")
    fit = result.coupling_fit
    if fit is not None:
        x = np.linspace(0.0, 1.0, 200)
        a = 1.0 / fit["f_pi_half_hz"] ** 2
        f = 1.0 / np.sqrt(a * (1.0 + fit["k_model"] * np.cos(np.pi * x)))
        ax.plot(x, f / 1e6, "-", lw=1.0,
                label=f"fit f = f_pi/2 / sqrt(1 + k cos phi), k_cc = {100 * result.cell_coupling:.3f} %")
    ax.set_xlabel("phase advance per cell (units of pi)")
    ax.set_ylabel("frequency (MHz)")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fixed_margins(fig, left=0.8, right=0.2, bottom=0.55, top=0.2)
    return save_figure(fig, path)


def write_figures(result: RFResult, folder: str | Path) -> list[Path]:
    """All four figures (:data:`FIGURES`) into ``folder``."""
    folder = Path(folder)
    makers = (plot_field_map, plot_axis_field, plot_surface_fields, plot_dispersion)
    return [make(result, folder / name) for make, name in zip(makers, FIGURES)]
