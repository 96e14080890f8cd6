"""Boundary integrals on the mechanical mesh's inner wall: Slater's vector and the wall loads.

Slater's theorem for a small wall displacement u (Slater 1946; the RF notes of the project):

    Δf/f = −∫_S (μ0|H|² − ε0|E|²) u·n dS / ∫_V (μ0|H|² + ε0|E|²) dV,

n pointing out of the vacuum (into the metal), dS = 2π r ds. The right-hand side is linear in u,
so on the n = 0 mechanical dofs it is one vector: Δf = gᵀu with

    g_i = −f ∫_S (μ0|H|² − ε0|E|²) φ_i·n dS / D,      D = ∫_V (μ0|H|² + ε0|E|²) dV = 4U.

The radiation pressure p = (μ0|H|² − ε0|E|²)/4 (peak amplitudes, time average) pushes the wall
along n (away from the vacuum) where p > 0; its load vector is l_i = ∫ p φ_i·n dS = −D g_i/(4f).

The integrals use Gauss points placed on the reference edges of the mechanical mesh's ``inner``
facets (the isoparametric P2 edges; :func:`cavityrom.fem.surface.wall_quadrature`, the load
vectors by :func:`cavityrom.fem.surface.boundary_load`), with the RF fields evaluated *at those points* by the rf
stage's exact point evaluation of its P2 H_phi (:meth:`cavityrom.rf.ModeField.evaluate`): no
field is interpolated from one mesh's nodes to the other's. Both meshes put their wall nodes on
the same exact contour curves (the geometry stage's segments), so a mechanical quadrature point
lies on the vacuum mesh's wall up to the P2 chord error of either mesh; a point that falls just
outside the vacuum mesh is moved into it along n by at most :data:`MAX_NUDGE_M` (recorded).
"""

from __future__ import annotations

import numpy as np

from ..fem.surface import WallQuadrature
from ..rf.solve import EPS0, MU0

__all__ = ["wall_fields_at", "MAX_NUDGE_M"]
#: largest inward move of a quadrature point that falls outside the vacuum mesh (m)
MAX_NUDGE_M = 1e-5


def wall_fields_at(field, quad: WallQuadrature) -> tuple[np.ndarray, np.ndarray, float]:
    """μ0|H|² and ε0|E|² of the RF mode ``field`` at the quadrature points of ``quad``.

    ``quad`` holds the inner wall of the mechanical mesh (normal into the vacuum); a point
    outside the vacuum mesh is moved along the normal into the vacuum by the smallest of 1e-8, 1e-7, 1e-6,
    :data:`MAX_NUDGE_M` that puts it inside. Returns (μ0 H², ε0 E², the largest move in m).
    """
    pts = np.column_stack([quad.r, quad.z])
    n = np.column_stack([quad.nr, quad.nz])
    moved = np.zeros(pts.shape[0])
    elem, ref, inside = field.locate(pts, strict=False)   # located once, re-located if nudged
    bad = ~inside
    for nudge in _NUDGES[1:]:
        if not bad.any():
            break
        idx = np.flatnonzero(bad)
        moved[idx] = nudge
        e, x, ok = field.locate(pts[idx] + nudge * n[idx], strict=False)
        elem[idx], ref[idx] = e, x
        bad[idx] = ~ok
    if bad.any():  # pragma: no cover - other contours
        raise ValueError("the mechanical inner wall does not lie on the rf stage's vacuum wall "
                         f"(points more than {MAX_NUDGE_M:g} m outside): different geometries?")
    H, Er, Ez = field.evaluate(pts + moved[:, None] * n, located=(elem, ref))
    nudge = float(moved.max())
    return MU0 * H**2, EPS0 * (Er**2 + Ez**2), nudge


_NUDGES = (0.0, 1e-8, 1e-7, 1e-6, MAX_NUDGE_M)
