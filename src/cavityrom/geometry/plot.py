"""Figure of the cavity profile and its mesh (``profile.png``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import save_figure
from .._layout import figure, styled
from .cavity import CavityGeometry
from .mesh import CavityMesh

__all__ = ["plot_profile"]

_COLOURS = {"end_left": "tab:red", "end_right": "tab:purple", "mid": "tab:green",
            "inner": "tab:blue", "outer": "tab:orange"}


def _draw_mesh(ax, mesh: CavityMesh, window: tuple[float, float, float, float]) -> None:
    """Triangles (straight-sided through their corners) and named boundaries inside a window (mm)."""
    from matplotlib.collections import LineCollection

    z0, z1, r0, r1 = window
    p = mesh.nodes * 1e3
    tri = mesh.triangles
    c = p[tri[:, :3]].mean(axis=1)
    keep = (c[:, 1] > z0 - 5) & (c[:, 1] < z1 + 5) & (c[:, 0] > r0 - 5) & (c[:, 0] < r1 + 5)
    # each element edge as corner - mid-side node - corner, so curved edges look curved
    edges = []
    for a, m, b in ((0, 3, 1), (1, 4, 2), (2, 5, 0)):
        edges.append(np.stack([p[tri[keep, a]], p[tri[keep, m]], p[tri[keep, b]]], axis=1))
    segs = np.concatenate(edges)[:, :, ::-1]  # (z, r) for plotting
    ax.add_collection(LineCollection(segs, colors="0.35", linewidths=0.4))
    for name, lines in mesh.boundaries.items():
        q = np.stack([p[lines[:, 0]], p[lines[:, 2]], p[lines[:, 1]]], axis=1)[:, :, ::-1]
        ax.add_collection(LineCollection(q, colors=_COLOURS.get(name, "k"), linewidths=1.6,
                                         label=name))
    ax.set_xlim(z0, z1)
    ax.set_ylim(r0, r1)
    ax.set_aspect("equal")
    ax.set_xlabel("z (mm)")
    ax.set_ylabel("r (mm)")


@styled
def plot_profile(geom: CavityGeometry, mesh: CavityMesh, path: str | Path) -> Path:
    """Write a PNG: the whole wall profile, and zooms (with the mesh) on the mid-plane and an iris.

    Parameters
    ----------
    geom : CavityGeometry
    mesh : CavityMesh
    path : str or Path
        Output PNG (written atomically).
    """
    from matplotlib.patches import Rectangle

    inner = geom.inner_contour(65) * 1e3
    outer = geom.outer_contour(65) * 1e3
    t = geom.wall_thickness_mm
    fig = figure(figsize=(12, 6.8), constrained_layout=True)
    gs = fig.add_gridspec(2, 2, height_ratios=[0.8, 1.0])
    ax = fig.add_subplot(gs[0, :])
    ax.fill(np.r_[inner[:, 1], outer[::-1, 1]], np.r_[inner[:, 0], outer[::-1, 0]],
            color="0.75", lw=0)
    ax.plot(inner[:, 1], inner[:, 0], color=_COLOURS["inner"], lw=1.0, label="inner (RF) surface")
    ax.plot(outer[:, 1], outer[:, 0], color=_COLOURS["outer"], lw=1.0,
            label=f"outer surface (offset {t:g} mm)")
    for g in geom.rings:
        ax.add_patch(Rectangle((g.z_center_mm - g.thickness_mm / 2, g.r_inner_mm), g.thickness_mm,
                                   g.r_outer_mm - g.r_inner_mm, color="0.45", lw=0))
    zm = geom.mid_plane_z_m * 1e3
    ax.axvline(zm, color=_COLOURS["mid"], ls="--", lw=1.0, label=f"mid-plane z = {zm:.3f} mm")
    ax.set_xlabel("z (mm)")
    ax.set_ylabel("r (mm)")
    ax.set_aspect("auto")
    ax.set_ylim(0, inner[:, 0].max() + t + 10)
    ax.set_xlim(-10, geom.total_length_mm + 10)
    title = (f"{geom.cells}-cell cavity wall: active length {geom.active_length_mm:.3f} mm, "
             f"total {geom.total_length_mm:.3f} mm, t = {t:g} mm")
    if geom.wall_angle_deg.get("mid") is not None:
        title += f", mid-cell wall angle {geom.wall_angle_deg['mid']:.2f} deg"
    ax.set_title(title)
    ax.legend(loc="lower center", fontsize=8, ncol=3, framealpha=0.9)

    # zoom 1: the mid-plane cross-section with the mesh
    r_mid = geom.inner_radius_at_mid_mm()
    w = max(4 * t, 6 * mesh.size_mm) if np.isfinite(mesh.size_mm) else 4 * t
    ax1 = fig.add_subplot(gs[1, 0])
    _draw_mesh(ax1, mesh, (zm - w, zm + w, r_mid - 0.45 * w, r_mid + t + 0.25 * w))
    ax1.set_title(f"mesh at the mid-plane ({mesh.n_elements} triangle6, "
                  f"{mesh.n_nodes} nodes, size {mesh.size_mm:g} mm)", fontsize=9)
    ax1.legend(loc="lower left", fontsize=7)

    # zoom 2: an iris (or the left end for a plain tube) with the mesh
    ax2 = fig.add_subplot(gs[1, 1])
    if geom.cells >= 1:
        z_iris = geom.config.beam_pipe_length_mm[0]
        if geom.cells >= 2:
            z_iris += geom.config.end_cell_left.L + geom.config.mid_cell.L
            r_iris = geom.config.mid_cell.Ri
            label = "first iris between cells"
        else:
            r_iris = geom.config.end_cell_left.Ri
            label = "left end iris"
        _draw_mesh(ax2, mesh, (z_iris - 1.6 * w, z_iris + 1.6 * w, r_iris - 0.2 * w, r_iris + 1.6 * w))
        ax2.set_title(f"mesh at the {label} (z = {z_iris:.3f} mm)", fontsize=9)
    else:
        _draw_mesh(ax2, mesh, (-0.5 * w, 1.5 * w, r_mid - 0.5 * w, r_mid + 0.5 * w + t))
        ax2.set_title("mesh at the left end face", fontsize=9)
    ax2.legend(loc="upper center", fontsize=7, ncol=2)
    return save_figure(fig, path)
