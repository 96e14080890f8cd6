"""Move a wall mesh onto a nearby geometry without remeshing (same nodes, same topology).

Every node x of the wall has *wall coordinates* (k, u, d): the segment k of the inner contour and
the parameter u ∈ [0, 1] of its foot point P_k(u), and the distance d ∈ [0, t] along the normal
n_k(u) into the metal, x = P_k(u) + d n_k(u). The wall is the exact normal offset of the inner
contour (:mod:`cavityrom.geometry.mesh`), so on another geometry with the same segments (a
changed wall thickness, pipe length, half-cell ellipse, ...) the node goes to

    x' = P'_k(u) + d (t'/t) n'_k(u),

which maps the inner contour onto the new inner contour, the outer wall onto the new outer wall
and the end faces and the mid-plane line (radial lines along the normal at segment ends) onto
theirs. A small change of a geometric parameter thus moves the nodes smoothly: frequencies
computed on the moved mesh are a smooth function of the parameter, as needed for finite-
difference derivatives, while a fresh Gmsh mesh of each perturbed geometry may change its
topology and jump (by 0.2 % at a 4 mm mesh of one cell, measured; ``tests/test_calibrate.py``).

Stiffening rings are not part of the offset wall: a geometry with rings cannot be morphed.

Examples
--------
>>> import dataclasses
>>> from cavityrom.config import default_config
>>> from cavityrom.geometry import build_geometry, mesh_geometry
>>> g = dataclasses.replace(default_config().geometry, cells=0)
>>> old, new = build_geometry(g), build_geometry(dataclasses.replace(g, wall_thickness_mm=3.0))
>>> moved = morph_mesh(mesh_geometry(old, 4.0), old, new)
>>> round(float(moved.nodes[:, 0].max() * 1e3), 9)     # outer radius 39 + 3.0 mm
42.0
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from .cavity import CavityGeometry
from .mesh import CavityMesh

__all__ = ["wall_coordinates", "morph_mesh", "can_morph", "MorphError", "MeshMorph"]

_MM = 1e-3
_SAMPLES = 65
#: a node farther than this (relative to the wall thickness) from its (k, u, d) image is refused
_TOL = 1e-7


class MorphError(ValueError):
    """The mesh cannot be moved onto the other geometry (rings, other segments, a stray node)."""


def can_morph(old: CavityGeometry, new: CavityGeometry) -> bool:
    """True when both walls are plain offsets (no rings) of contours with the same segments."""
    if old.rings or new.rings or len(old.segments_mm) != len(new.segments_mm):
        return False
    return all(type(a) is type(b) for a, b in zip(old.segments_mm, new.segments_mm))


def _foot(seg, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Newton on g(u) = (P(u) − x)·P'(u) = 0 from ``u``, kept in [0, 1]."""
    for _ in range(30):
        p, d1, d2 = seg.point(u), seg.derivative(u), seg.second_derivative(u)
        diff = p - x
        g = np.einsum("ij,ij->i", diff, d1)
        gp = np.einsum("ij,ij->i", d1, d1) + np.einsum("ij,ij->i", diff, d2)
        gp = np.where(gp > 0, gp, np.einsum("ij,ij->i", d1, d1))
        step = g / gp
        u = np.clip(u - step, 0.0, 1.0)
        if np.max(np.abs(step), initial=0.0) < 1e-15:
            break
    return u


def wall_coordinates(geom: CavityGeometry, nodes_mm: np.ndarray) -> tuple[np.ndarray, ...]:
    """(k, u, d) of every node (module docstring), ``nodes_mm`` (N, 2) [r, z] in mm.

    Raises
    ------
    MorphError
        A node that is not x = P_k(u) + d n_k(u) with 0 <= u <= 1 on any segment (e.g. in a ring).
    """
    segs = geom.segments_mm
    us = np.linspace(0.0, 1.0, _SAMPLES)
    samples = np.vstack([s.point(us) for s in segs])
    _, nearest = cKDTree(samples).query(nodes_mm)
    k = nearest // _SAMPLES
    u = us[nearest % _SAMPLES]
    t = geom.wall_thickness_mm
    best = np.full(len(nodes_mm), np.inf)
    out_k, out_u, out_d = k.copy(), u.copy(), np.zeros(len(nodes_mm))
    for shift in (0, -1, 1):  # the nearest sample's segment, else a neighbour (near a joint)
        kk = np.clip(k + shift, 0, len(segs) - 1)
        todo = np.flatnonzero(best > _TOL * t)
        for j in np.unique(kk[todo]):
            sel = todo[kk[todo] == j]
            seg = segs[j]
            start = u[sel] if shift == 0 else np.full(sel.size, 0.0 if shift > 0 else 1.0)
            uu = _foot(seg, nodes_mm[sel], start)
            p, n = seg.point(uu), seg.normal(uu)
            d = np.einsum("ij,ij->i", nodes_mm[sel] - p, n)
            miss = np.linalg.norm(nodes_mm[sel] - (p + d[:, None] * n), axis=1)
            better = miss < best[sel]
            idx = sel[better]
            best[idx], out_k[idx], out_u[idx], out_d[idx] = miss[better], j, uu[better], d[better]
    if np.any(best > _TOL * t):
        i = int(np.argmax(best))
        raise MorphError(f"node {i} at {nodes_mm[i].round(6).tolist()} mm is not on a normal of "
                         f"the inner contour (off by {best[i]:.3g} mm)")
    return out_k, out_u, out_d


class MeshMorph:
    """A mesh of one geometry with its wall coordinates (k, u, d) computed once, to be moved onto
    many nearby geometries (:meth:`onto`): a reduced-basis study moves one mesh per sample.

    Raises
    ------
    MorphError
        ``geometry`` has rings, or a node of ``mesh`` is off the wall coordinates.
    """

    def __init__(self, mesh: CavityMesh, geometry: CavityGeometry):
        if geometry.rings:
            raise MorphError("a geometry with stiffening rings cannot be morphed")
        self.mesh, self.geometry = mesh, geometry
        self.k, self.u, self.d = wall_coordinates(geometry, np.asarray(mesh.nodes) / _MM)
        self._rows = [np.flatnonzero(self.k == j) for j in range(len(geometry.segments_mm))]

    def onto(self, new: CavityGeometry) -> CavityMesh:
        """The mesh moved onto ``new`` (module docstring); same nodes, same topology."""
        if not can_morph(self.geometry, new):
            raise MorphError("the geometries differ in their segments or carry stiffening rings")
        scale = new.wall_thickness_mm / self.geometry.wall_thickness_mm
        moved = np.empty((self.k.size, 2))
        for sel, seg in zip(self._rows, new.segments_mm):
            if sel.size:
                u = self.u[sel]
                moved[sel] = seg.point(u) + (self.d[sel] * scale)[:, None] * seg.normal(u)
        return dataclasses.replace(self.mesh, nodes=moved * _MM,
                                   boundaries={n: v.copy() for n, v in self.mesh.boundaries.items()})


def morph_mesh(mesh: CavityMesh, old: CavityGeometry, new: CavityGeometry) -> CavityMesh:
    """``mesh`` of ``old`` with its nodes moved onto ``new`` (module docstring).

    Raises
    ------
    MorphError
        Rings, a different segment list (:func:`can_morph`), or a node off the wall coordinates.
    """
    if not can_morph(old, new):
        raise MorphError("the geometries differ in their segments or carry stiffening rings")
    return MeshMorph(mesh, old).onto(new)
