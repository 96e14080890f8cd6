"""Figures of the modal stage: frequency chart, deformed r-z sections, 3-D view of bending.

All functions write one PNG (atomically) and return its path; the figures are made without pyplot
(:mod:`cavityrom._layout`), so the caller's matplotlib backend is left alone.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import skfem
from matplotlib.lines import Line2D
from matplotlib.tri import Triangulation

from .._io import save_figure
from .._layout import figure, fixed_margins, styled, subplots
from .classify import FAMILIES
from .export import P2Nodes
from .result import ModalResult, Mode

__all__ = ["frequency_chart", "section_shapes", "bending_3d", "FAMILY_COLOURS"]


FAMILY_COLOURS = {"rigid": "0.5", "longitudinal": "tab:blue", "torsional": "tab:green",
                  "bending": "tab:red", "shell": "tab:purple"}
_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


@styled
def frequency_chart(result: ModalResult, path: str | Path) -> Path:
    """Frequencies of every mode: one row per support, one line per family, marker = harmonic.

    Each marker is one harmonic mode; n >= 1 markers stand for a pair of 3-D modes.
    """
    supports = result.supports
    fig, axes = subplots(len(supports), 1, figsize=(9, 1.2 + 1.5 * len(supports)),
                             sharex=True, squeeze=False)
    families = [f for f in FAMILIES if any(m.family == f for m in result.modes)]
    for ax, bc in zip(axes[:, 0], supports):
        for n in result.harmonics:
            for j, fam in enumerate(families):
                f = [m.frequency_hz for m in result.select(bc=bc, harmonic=n, family=fam)]
                if f:
                    ax.scatter(f, np.full(len(f), j), marker=_MARKERS[n % len(_MARKERS)],
                               color=FAMILY_COLOURS[fam], s=28, zorder=3)
        ax.set_yticks(range(len(families)), families)
        ax.set_ylim(-0.6, len(families) - 0.4)
        ax.set_title(bc, loc="left", fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    handles = [Line2D([], [], marker=_MARKERS[n % len(_MARKERS)], ls="", color="k",
                          label=f"harmonic n = {n}" + (" (pairs in 3-D)" if n else ""))
               for n in result.harmonics]
    axes[0, 0].legend(handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.12), ncol=4,
                      fontsize=8, frameon=False)
    axes[-1, 0].set_xlabel("frequency (Hz)")
    fig.suptitle("Natural frequencies per support and mode family")
    fixed_margins(fig, rows=len(supports), left=1.2, right=0.2, bottom=0.5, top=0.75, hgap=0.35)
    return save_figure(fig, path)


def first_of_each_family(result: ModalResult, bc: str, per_family: int = 1) -> list[Mode]:
    """The lowest ``per_family`` elastic modes of every family present for ``bc`` (in family
    order), those whose shapes ``result`` holds."""
    out = []
    for fam in FAMILIES[1:]:
        modes = sorted(result.select(bc=bc, family=fam), key=lambda m: m.frequency_hz)
        out += [m for m in modes[:per_family] if m.key in result.shapes]
    return out


@styled
def section_shapes(result: ModalResult, basis: skfem.Basis, bc: str, path: str | Path,
                   per_family: int = 1) -> Path:
    """Deformed r-z sections of the first mode(s) of each family under support ``bc``.

    In-plane motion (U_z, U_r) deforms the section (scaled to be visible); the colour is the
    circumferential amplitude U_θ for torsional modes and |U| otherwise.
    """
    chosen = first_of_each_family(result, bc, per_family)
    nodes = P2Nodes(basis)
    # corner nodes only (P2 node k < number of vertices is mesh vertex k): at plotting scale the
    # straight-sided triangles are indistinguishable and 4x cheaper than the P2 sub-triangles
    mesh = basis.mesh
    tris = mesh.t.T
    nv = mesh.nvertices
    r_mm, z_mm = nodes.points[:nv, 0] * 1e3, nodes.points[:nv, 1] * 1e3
    extent = max(np.ptp(z_mm), np.ptp(r_mm))
    edges = mesh.facets[:, mesh.boundary_facets()]
    # the undeformed boundary as one polyline with NaN breaks (one artist, not one per edge)
    seg = np.stack([mesh.p[::-1, edges[0]].T, mesh.p[::-1, edges[1]].T,
                    np.full((edges.shape[1], 2), np.nan)], axis=1).reshape(-1, 2) * 1e3
    fig, axes = subplots(max(len(chosen), 1), 1, figsize=(11, 0.6 + 1.9 * max(len(chosen), 1)),
                             squeeze=False)
    for ax, mode in zip(axes[:, 0], chosen):
        U = nodes.field(result.shape(mode))[:nv] * 1e3  # mm per unit modal coordinate
        inplane = np.hypot(U[:, 0], U[:, 1])
        torsion = mode.family == "torsional"
        scale = 0.0 if torsion else 0.04 * extent / max(inplane.max(), 1e-300)
        colour = U[:, 2] if torsion else np.linalg.norm(U, axis=1)
        ax.plot(seg[:, 0], seg[:, 1], color="0.6", lw=0.5)
        # Gouraud shading between the corner values: one Agg call for the whole mesh (flat
        # shading draws one path per triangle, 7556 on the default mesh)
        pc = ax.tripcolor(Triangulation(z_mm + scale * U[:, 1], r_mm + scale * U[:, 0], tris),
                          colour, shading="gouraud",
                          cmap="coolwarm" if torsion else "viridis", rasterized=True)
        fig.colorbar(pc, ax=ax, pad=0.01,
                     label=("U_θ" if torsion else "|U|") + " (mm, φᵀMφ = 1 kg)")
        ax.set_title(f"{bc}, n = {mode.harmonic}, mode {mode.index}: {mode.frequency_hz:.2f} Hz, "
                     f"{mode.family}" + ("" if torsion else f" (deformation x{scale:.3g})"),
                     fontsize=9, loc="left")
        ax.set_xlabel("z (mm)")
        ax.set_ylabel("r (mm)")
    fixed_margins(fig, rows=max(len(chosen), 1), left=0.75, right=0.1, bottom=0.5, top=0.3, hgap=0.8)
    return save_figure(fig, path)


def _outer_chain(mesh: skfem.Mesh, facets: dict[str, np.ndarray]) -> np.ndarray:
    """Vertex indices of the ``outer`` boundary, ordered along it from its lowest-z end."""
    facets = facets.get("outer")
    if facets is None or len(facets) == 0:
        facets = mesh.boundary_facets()
    edges = mesh.facets[:, facets].T
    nbrs: dict[int, list[int]] = {}
    for a, b in edges:
        nbrs.setdefault(int(a), []).append(int(b))
        nbrs.setdefault(int(b), []).append(int(a))
    ends = [v for v, nb in nbrs.items() if len(nb) == 1]
    start = min(ends or nbrs, key=lambda v: mesh.p[1, v])
    chain, prev = [start], None
    while True:
        nxt = [v for v in nbrs[chain[-1]] if v != prev and v != chain[0]]
        if not nxt:
            break
        prev = chain[-1]
        chain.append(nxt[0])
    return np.array(chain)


@styled
def bending_3d(result: ModalResult, basis: skfem.Basis, facets: dict[str, np.ndarray],
               path: str | Path, n_theta: int = 24, max_points: int = 90) -> Path:
    """3-D view of the outer surface in the first n = 1 (bending) mode of every support.

    u_r = U_r cos θ, u_θ = U_θ sin θ, u_z = U_z cos θ on the surface of revolution of the outer
    contour; colour = displacement magnitude.
    """
    chain = _outer_chain(basis.mesh, facets)
    chain = chain[np.unique(np.linspace(0, chain.size - 1, min(chain.size, max_points)).round().astype(int))]
    nodes = P2Nodes(basis)  # P2 node k < number of vertices is mesh vertex k
    r, z = basis.mesh.p[0, chain], basis.mesh.p[1, chain]
    modes = [m for bc in result.supports for m in first_of_each_family(result, bc)
             if m.family == "bending" and m.harmonic == 1]
    ncol, nrow = 1, max(1, len(modes))   # long bodies: one view per row
    fig = figure(figsize=(12, 2.6 * nrow))
    theta = np.linspace(0, 2 * np.pi, n_theta + 1)
    for k, mode in enumerate(modes):
        U = nodes.field(result.shape(mode))[chain]
        amp = np.max(np.linalg.norm(U, axis=1))
        s = 0.1 * np.ptp(z) / max(amp, 1e-300)
        R, T = np.meshgrid(r, theta, indexing="ij")
        ur, uz, ut = (U[:, i][:, None] * s for i in range(3))
        ur_t, ut_t, uz_t = ur * np.cos(T), ut * np.sin(T), uz * np.cos(T)
        X = (R + ur_t) * np.cos(T) - ut_t * np.sin(T)
        Y = (R + ur_t) * np.sin(T) + ut_t * np.cos(T)
        Z = z[:, None] + uz_t
        mag = np.sqrt(ur_t**2 + ut_t**2 + uz_t**2)
        ax = fig.add_subplot(nrow, ncol, k + 1, projection="3d")
        # the cos θ partner bends in the x-z plane: show x upwards
        ax.plot_surface(Z * 1e3, Y * 1e3, X * 1e3, facecolors=matplotlib.colormaps["viridis"](mag / mag.max()),
                        rstride=1, cstride=1, linewidth=0, antialiased=False, shade=True)
        ax.set_xlabel("z (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_zlabel("x (mm)")
        ax.set_box_aspect((np.ptp(Z), np.ptp(Y), np.ptp(X)), zoom=1.35)
        ax.view_init(elev=18, azim=-80)
        ax.set_title(f"{mode.bc}: first bending mode, {mode.frequency_hz:.2f} Hz (n = 1, pair)\n"
                     f"colour: |u|, deformation x{s:.3g} (φᵀMφ = 1 kg)", fontsize=9)
    fixed_margins(fig, rows=nrow, left=0.1, right=0.1, bottom=0.05, top=0.45, hgap=0.45)
    return save_figure(fig, path)
