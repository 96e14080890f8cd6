"""Boundary integrals on the mechanical mesh's inner wall: Slater's vector and the wall loads.

Slater's theorem for a small wall displacement u (Slater 1946; the RF notes of the project):

    Δf/f = −∫_S (μ0|H|² − ε0|E|²) u·n dS / ∫_V (μ0|H|² + ε0|E|²) dV,

n pointing out of the vacuum (into the metal), dS = 2π r ds. The right-hand side is linear in u,
so on the n = 0 mechanical dofs it is one vector: Δf = gᵀu with

    g_i = −f ∫_S (μ0|H|² − ε0|E|²) φ_i·n dS / D,      D = ∫_V (μ0|H|² + ε0|E|²) dV = 4U.

The radiation pressure p = (μ0|H|² − ε0|E|²)/4 (peak amplitudes, time average) pushes the wall
along n (away from the vacuum) where p > 0; its load vector is l_i = ∫ p φ_i·n dS = −D g_i/(4f).

The integrals use Gauss points placed on the reference edges of the mechanical mesh's ``inner``
facets (the isoparametric P2 edges), with the RF fields evaluated *at those points* by the rf
stage's exact point evaluation of its P2 H_phi (:meth:`cavityrom.rf.ModeField.evaluate`): no
field is interpolated from one mesh's nodes to the other's. Both meshes put their wall nodes on
the same exact contour curves (the geometry stage's segments), so a mechanical quadrature point
lies on the vacuum mesh's wall up to the P2 chord error of either mesh; a point that falls just
outside the vacuum mesh is moved into it along n by at most :data:`MAX_NUDGE_M` (recorded).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from skfem import Basis, LinearForm, asm

from ..geometry.contour import gauss_legendre
from ..rf.solve import EPS0, MU0

__all__ = ["WallQuadrature", "wall_quadrature", "wall_fields_at", "boundary_load",
           "FACET_POINTS", "MAX_NUDGE_M"]

#: Gauss points per facet (exact to degree 9 along the edge)
FACET_POINTS = 5
#: largest inward move of a quadrature point that falls outside the vacuum mesh (m)
MAX_NUDGE_M = 1e-5


class WallQuadrature(NamedTuple):
    """Quadrature of one boundary of the mechanical mesh, grouped by local edge index.

    ``parts`` holds per group (vector basis on the elements, line weight ``ds`` (nel, nq) in m);
    ``r``, ``z``, ``nr``, ``nz``, ``ds`` are the flattened points, unit normal *out of the metal*
    (for the inner wall: into the vacuum) and weights, in the order of ``parts``.
    """

    parts: list
    r: np.ndarray
    z: np.ndarray
    nr: np.ndarray
    nz: np.ndarray
    ds: np.ndarray


def wall_quadrature(system, name: str) -> WallQuadrature:
    """Gauss points on the facets ``name`` of a :class:`~cavityrom.fem.HarmonicSystem`'s mesh.

    The points sit on the reference edges of the boundary elements, so no inverse of the curved
    element map is needed (the rf stage does the same on the vacuum mesh).
    """
    mesh = system.basis.mesh
    f = np.asarray(system.facets[name])
    elem = mesh.f2t[0, f]
    local = np.argmax(mesh.t2f[:, elem] == f[None, :], axis=0)
    t, w = gauss_legendre(FACET_POINTS)
    ref = {0: (np.array([t, 0 * t]), np.array([1.0, 0.0])),
           1: (np.array([1 - t, t]), np.array([-1.0, 1.0])),
           2: (np.array([0 * t, t]), np.array([0.0, 1.0]))}
    parts, cols = [], []
    for j, (X, d) in ref.items():
        sel = elem[local == j]
        if sel.size == 0:
            continue
        b = Basis(mesh, system.basis.elem, elements=sel, quadrature=(X, w))
        DF = b.mapping.DF(X, tind=sel)
        tr = DF[0, 0] * d[0] + DF[0, 1] * d[1]
        tz = DF[1, 0] * d[0] + DF[1, 1] * d[1]
        speed = np.hypot(tr, tz)
        nr, nz = tz / speed, -tr / speed
        x = np.asarray(b.global_coordinates())
        centre = mesh.p[:, mesh.t[:3, sel]].mean(axis=1)          # (2, nel)
        outward = (x[0] - centre[0][:, None]) * nr + (x[1] - centre[1][:, None]) * nz
        sgn = np.sign(outward)
        nr, nz = nr * sgn, nz * sgn
        ds = speed * w[None, :]
        parts.append((b, ds))
        cols.append((x[0].ravel(), x[1].ravel(), nr.ravel(), nz.ravel(), ds.ravel()))
    r, z, nr, nz, ds = (np.concatenate(c) for c in zip(*cols))
    return WallQuadrature(parts, r, z, nr, nz, ds)


def wall_fields_at(field, quad: WallQuadrature) -> tuple[np.ndarray, np.ndarray, float]:
    """μ0|H|² and ε0|E|² of the RF mode ``field`` at the quadrature points of ``quad``.

    ``quad`` holds the inner wall of the mechanical mesh (normal into the vacuum); a point
    outside the vacuum mesh is moved along the normal into the vacuum by the smallest of 1e-8, 1e-7, 1e-6,
    :data:`MAX_NUDGE_M` that puts it inside. Returns (μ0 H², ε0 E², the largest move in m).
    """
    pts = np.column_stack([quad.r, quad.z])
    n = np.column_stack([quad.nr, quad.nz])
    moved = np.zeros(pts.shape[0])
    bad = ~_inside(field, pts)
    for nudge in _NUDGES[1:]:
        if not bad.any():
            break
        moved[bad] = nudge
        bad[bad] = ~_inside(field, pts[bad] + nudge * n[bad])
    if bad.any():  # pragma: no cover - other contours
        raise ValueError("the mechanical inner wall does not lie on the rf stage's vacuum wall "
                         f"(points more than {MAX_NUDGE_M:g} m outside): different geometries?")
    H, Er, Ez = field.evaluate(pts + moved[:, None] * n)
    nudge = float(moved.max())
    return MU0 * H**2, EPS0 * (Er**2 + Ez**2), nudge


_NUDGES = (0.0, 1e-8, 1e-7, 1e-6, MAX_NUDGE_M)


def _inside(field, pts: np.ndarray) -> np.ndarray:
    """Which points the vacuum mesh holds."""
    return field.locate(pts, strict=False)[2]


def boundary_load(quad: WallQuadrature, density: np.ndarray, ndof: int) -> np.ndarray:
    """Load vector ``l_i = ∫ q φ_i·ν dS`` with ν the normal *into the metal* at the inner wall
    (−``quad``'s normal), dS = 2π r ds, for a scalar ``q`` (one value per quadrature point).

    With ``q = p`` a pressure (Pa) acting from the vacuum side this is the virtual work of the
    pressure; with ``q = μ0|H|² − ε0|E|²`` it is the numerator of Slater's vector.
    """
    out = np.zeros(ndof)
    k = 0
    for b, ds in quad.parts:
        nel, nq = ds.shape
        sl = slice(k, k + nel * nq)
        k += nel * nq
        qn_r = -(density[sl] * quad.nr[sl]).reshape(nel, nq)
        qn_z = -(density[sl] * quad.nz[sl]).reshape(nel, nq)
        c = 2 * np.pi * np.asarray(b.global_coordinates())[0] * ds / b.dx

        @LinearForm
        def form(v, w):
            return (v[0] * w["qr"] + v[1] * w["qz"]) * w["c"]

        out += asm(form, b, qr=qn_r, qz=qn_z, c=c)
    return out
