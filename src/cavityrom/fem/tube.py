"""Plain-tube r-z meshes meshed directly in scikit-fem: the verification mesh of the FE stage.

A tube of inner radius ``a``, wall ``t`` and length ``L`` is the rectangle [a, a + t] x [0, L]
of the r-z half plane. :func:`tube_mesh` returns a second-order triangle mesh and the facets of
the boundaries named as :meth:`CavityMesh.to_skfem` names them (``end_left``, ``end_right``,
``mid``, ``inner``, ``outer``), found by coordinates.

Examples
--------
>>> mesh, facets = tube_mesh(0.039, 0.0028, 0.5, n_radial=2, n_axial=20)
>>> sorted(facets)
['end_left', 'end_right', 'inner', 'mid', 'outer']
>>> len(facets["mid"]), len(facets["end_left"])
(2, 2)
"""

from __future__ import annotations

import numpy as np
from skfem import MeshTri, MeshTri2

from ..config import Bound, check_value
from ..errors import InputError

__all__ = ["tube_mesh"]

_LENGTH = Bound("a tube dimension", "m", lo=0.0, lo_open=True)


def tube_mesh(
    inner_radius_m: float,
    thickness_m: float,
    length_m: float,
    n_radial: int = 2,
    n_axial: int = 40,
) -> tuple[MeshTri2, dict[str, np.ndarray]]:
    """Second-order triangle mesh of a tube wall in the r-z plane, with named facets.

    Parameters
    ----------
    inner_radius_m, thickness_m, length_m : float
        Tube dimensions (m); ``inner_radius_m > 0`` (the axis is not part of the body).
    n_radial, n_axial : int
        Elements across the wall and along the tube; ``n_axial`` is rounded up to an even
        number so that the mid-plane z = L/2 is a mesh line.

    Returns
    -------
    mesh : skfem.MeshTri2
        ``p[0] = r``, ``p[1] = z``.
    facets : dict
        ``end_left`` (z = 0), ``end_right`` (z = L), ``mid`` (interior line z = L/2),
        ``inner`` (r = a), ``outer`` (r = a + t).
    """
    for name, value in (("inner_radius_m", inner_radius_m), ("thickness_m", thickness_m),
                        ("length_m", length_m)):
        check_value(name, value, float, _LENGTH)
    for name, value in (("n_radial", n_radial), ("n_axial", n_axial)):
        if not value >= 1:
            raise InputError(name, f"must be >= 1 (elements in that direction), got {value!r}")
    n_axial += n_axial % 2
    a, t, L = inner_radius_m, thickness_m, length_m
    base = MeshTri.init_tensor(np.linspace(a, a + t, n_radial + 1), np.linspace(0, L, n_axial + 1))
    mesh = MeshTri2.from_mesh(base)
    tol = 1e-9 * max(L, a + t)
    facets = {
        "end_left": mesh.facets_satisfying(lambda x: np.abs(x[1]) < tol, boundaries_only=True),
        "end_right": mesh.facets_satisfying(lambda x: np.abs(x[1] - L) < tol, boundaries_only=True),
        "mid": mesh.facets_satisfying(lambda x: np.abs(x[1] - L / 2) < tol),
        "inner": mesh.facets_satisfying(lambda x: np.abs(x[0] - a) < tol, boundaries_only=True),
        "outer": mesh.facets_satisfying(lambda x: np.abs(x[0] - a - t) < tol, boundaries_only=True),
    }
    return mesh, facets
