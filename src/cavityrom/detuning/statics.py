"""Static n = 0 solves with the fem stage's operators: clamps, an end spring, and the figures.

Every static figure of the detuning stage is ``x = K⁻¹ f`` on the n = 0 system
(``modes.system(0)``) with a set of clamped dofs, followed by ``Δf = gᵀx`` with Slater's vector
g (:mod:`cavityrom.detuning.wall`). U_θ is uncoupled from (U_r, U_z) at n = 0 and carries no
load here, so the solves run on the (U_r, U_z) dofs only.

An axial spring k between the face ``end_left`` and ground (the other end clamped, the spring
face's U_r and U_θ clamped: :mod:`cavityrom.fem.springs`) adds ``k a aᵀ`` to K, a rank-one update:
with ``x0 = K⁻¹ f`` and ``y = K⁻¹ a`` (K without the spring, spring face U_z free),

    x(k) = x0 − y · k aᵀx0 / (1 + k aᵀy)             (Sherman-Morrison),

so the whole curve K_L(k_end) costs two solves.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..fem.springs import face_axial_dofs
from ..linalg import factorise

__all__ = ["StaticSolver", "clamp_dofs"]


def clamp_dofs(system, faces: tuple[str, ...], released_axial: tuple[str, ...] = ()) -> np.ndarray:
    """All dofs on ``faces`` except the U_z dofs of the faces in ``released_axial`` (sorted)."""
    parts = [np.zeros(0, dtype=np.int64)]
    for name in faces:
        d = system.basis.get_dofs(facets=np.asarray(system.facets[name])).all()
        if name in released_axial:
            d = np.setdiff1d(d, face_axial_dofs(system, name))
        parts.append(d)
    return np.unique(np.concatenate(parts))


class StaticSolver:
    """One factorisation of K on the free (U_r, U_z) dofs of a clamp set; ``solve(f)`` → x."""

    def __init__(self, system, clamped: np.ndarray):
        theta = system.component_dofs["theta"]
        self.ndof = system.ndof
        self.dofs = np.setdiff1d(np.arange(system.ndof), np.union1d(clamped, theta))
        self.lu = factorise(sp.csr_matrix(system.K[self.dofs][:, self.dofs]))

    def solve(self, f: np.ndarray) -> np.ndarray:
        x = np.zeros(self.ndof)
        x[self.dofs] = self.lu.solve(np.asarray(f, dtype=float)[self.dofs])
        return x
