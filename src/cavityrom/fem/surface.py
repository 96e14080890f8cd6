"""Surface integrals on a named boundary of the r-z mesh: Gauss points on the facets of the
isoparametric P2 elements, normal loads and the end-face mean row.

The points are placed on the reference edges of the boundary elements (no inverse of the curved
element map, which skfem's FacetBasis would need on curved P2 facets), with the unit normal and
the line weight from the element map's tangent. A surface of revolution has dS = 2π r ds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from skfem import Basis, LinearForm, asm

from ..errors import InputError
from ..geometry.contour import gauss_legendre

__all__ = ["WallQuadrature", "wall_quadrature", "boundary_load", "face_area_m2", "face_mean_row",
           "FACET_POINTS"]

#: Gauss points per facet (exact to degree 9 along the edge)
FACET_POINTS = 5


class WallQuadrature(NamedTuple):
    """Quadrature of one boundary of the mechanical mesh, grouped by local edge index.

    ``parts`` holds per group (vector basis on the elements, line weight ``ds`` (nel, nq) in m);
    ``r``, ``z``, ``nr``, ``nz``, ``ds`` are the flattened points, unit normal *out of the metal*
    (for the inner wall of the cavity: into the vacuum) and weights, in the order of ``parts``.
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

    Examples
    --------
    >>> from cavityrom.config import default_config
    >>> from cavityrom.fem import assemble, tube_mesh
    >>> mesh, facets = tube_mesh(0.039, 0.0028, 0.3, n_radial=1, n_axial=10)
    >>> system = assemble(mesh, facets, default_config().material, harmonic=0)
    >>> q = wall_quadrature(system, "inner")
    >>> round(float(np.sum(2 * np.pi * q.r * q.ds)) / (2 * np.pi * 0.039 * 0.3), 12)
    1.0
    >>> round(float(face_mean_row(system, "end_left") @ system.axial_unit_displacement()), 12)
    1.0

    Raises
    ------
    InputError
        When the mesh has no boundary ``name``.
    """
    mesh = system.basis.mesh
    facets = system.facets.get(name)
    if facets is None or len(facets) == 0:
        raise InputError("facets", f"the mesh has no boundary named {name!r} "
                                   f"(has: {', '.join(sorted(system.facets)) or 'none'})")
    f = np.asarray(facets)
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


def boundary_load(quad: WallQuadrature, density: np.ndarray, ndof: int) -> np.ndarray:
    """Load vector ``l_i = ∫ q φ_i·ν dS`` with ν = −``quad``'s normal (the normal into the body),
    dS = 2π r ds, for a scalar ``q`` (one value per quadrature point).

    With ``q = p`` a pressure (Pa) acting on the surface this is the virtual work of the
    pressure; on the inner wall with ``q = μ0|H|² − ε0|E|²`` it is the numerator of Slater's
    vector (ν: out of the vacuum, into the metal).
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


def _area(quad: WallQuadrature) -> float:
    return float(np.sum(2 * np.pi * quad.r * quad.ds))


def face_area_m2(system, name: str) -> float:
    """Area of the 3-D surface swept by the named r-z boundary line, ∫ 2π r ds (m²)."""
    return _area(wall_quadrature(system, name))


def face_mean_row(system, name: str) -> np.ndarray:
    """Row a with aᵀx = the area-weighted mean of U_z over the flat end face ``name`` (its normal
    ±z); also the load vector of a uniform +z traction of total 1 N on it (virtual work, the
    paper's eq. 23, and the end-face sensor of eq. 29)."""
    quad = wall_quadrature(system, name)
    area = _area(quad)
    sign = -float(np.sign(np.mean(quad.nz)))   # boundary_load integrates along minus the normal
    return sign * boundary_load(quad, np.full(quad.r.size, 1.0 / area), system.ndof)
