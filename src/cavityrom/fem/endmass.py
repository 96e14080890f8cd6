"""Lumped masses on the end faces (``[geometry] end_mass_kg = [left, right]``), as an additive
mass matrix.

A mass m on an end face (a flange, an end group) is spread as a uniform surface density
μ = m / A over the face's area A = 2π ∫ r ds (the annulus between the face's inner and outer
radius), on all three displacement components:

    M_end = c_n μ ∫_face (U·V) r ds,      c_n = 2π (n = 0), π (n >= 1)

(the θ-integral of the Fourier harmonic, as in the volume mass). So for every rigid translation
of the face (axial U_z = 1 at n = 0, lateral U_r = 1, U_θ = −1 at n = 1) the added kinetic mass is
exactly m: the face carries the mass as a rigid attachment would. Its rotary inertia about the
axis (U_θ = r) is that of a thin annulus of the face's radii, μ ∫ r² dA; a real flange of larger
radius has more, which a calibrated end mass absorbs only in the modes that feel it. The matrix is
the consistent (area-weighted) one, not a diagonal lumping: it integrates the P2 traces exactly.

Examples
--------
>>> from cavityrom.fem.tube import tube_mesh
>>> from cavityrom.fem.system import harmonic_basis
>>> mesh, facets = tube_mesh(0.039, 0.0028, 0.3, n_radial=1, n_axial=10)
>>> basis = harmonic_basis(mesh)
>>> M = end_mass_matrix(basis, facets, (0.5, 0.0), harmonic=0)
>>> import numpy as np
>>> e = np.zeros(basis.N); e[basis.split_indices()[1]] = 1.0
>>> round(float(e @ M @ e), 12)
0.5
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import scipy.sparse as sp
from skfem import BilinearForm, FacetBasis, Functional, asm

from ..errors import InputError
from .forms import harmonic_weight

__all__ = ["END_FACES", "check_end_mass", "end_mass_matrix", "face_area"]

#: the named boundaries that carry ``end_mass_kg[0]`` and ``end_mass_kg[1]``
END_FACES = ("end_left", "end_right")


def check_end_mass(end_mass_kg, parameter: str = "geometry.end_mass_kg") -> tuple[float, float]:
    """``(left, right)`` as floats if both are finite and >= 0 kg, else :class:`InputError`."""
    try:
        left, right = (float(m) for m in end_mass_kg)
    except (TypeError, ValueError):
        raise InputError(parameter, f"must be [left, right] in kg, got {end_mass_kg!r}") from None
    for m in (left, right):
        if not (np.isfinite(m) and m >= 0):
            raise InputError(parameter, f"must be finite masses >= 0 kg, got {end_mass_kg!r}")
    return left, right


@Functional
def _ring_area(w):
    return 2.0 * np.pi * w.x[0]


def _face_basis(basis, facets: Mapping[str, np.ndarray], name: str) -> FacetBasis:
    if name not in facets or len(facets[name]) == 0:
        raise InputError("geometry.end_mass_kg", f"the mesh has no boundary {name!r} to carry "
                                                 "an end mass")
    return FacetBasis(basis.mesh, basis.elem, facets=np.asarray(facets[name]),
                      intorder=basis.intorder if hasattr(basis, "intorder") else 4)


def face_area(basis, facets: Mapping[str, np.ndarray], name: str) -> float:
    """Area (m²) of the end face ``name``: 2π ∫ r ds over its facets."""
    return float(asm(_ring_area, _face_basis(basis, facets, name)))


def end_mass_matrix(basis, facets: Mapping[str, np.ndarray], end_mass_kg: Sequence[float],
                    harmonic: int) -> sp.csr_matrix:
    """The additive mass matrix M_end of the end masses (module docstring), kg.

    Parameters
    ----------
    basis : skfem.Basis
        The vector P2 basis (U_r, U_z, U_θ) of the harmonic system (same dof numbering).
    facets : mapping
        Boundary name -> facet indices; ``end_left`` and ``end_right`` carry the masses.
    end_mass_kg : (float, float)
        Mass on the left and the right end face, kg (>= 0).
    harmonic : int
        Fourier harmonic n (θ-integral 2π for n = 0, π for n >= 1).

    Returns
    -------
    scipy.sparse.csr_matrix
        ``c_n μ ∫ U·V r ds`` summed over both faces, μ = m / A (zero matrix if both are 0).
    """
    c = harmonic_weight(int(harmonic))
    out = sp.csr_matrix((basis.N, basis.N))
    for name, mass in zip(END_FACES, end_mass_kg):
        if mass == 0:
            continue
        fb = _face_basis(basis, facets, name)
        mu = float(mass) / float(asm(_ring_area, fb))

        @BilinearForm
        def _form(u, v, w, mu=mu):
            uv = np.einsum("i...,i...->...", np.asarray(u), np.asarray(v))
            return c * mu * uv * w.x[0]

        out = out + sp.csr_matrix(asm(_form, fb))
    return sp.csr_matrix(out)
