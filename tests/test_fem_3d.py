"""Independent 3-D check: a short tube with scikit-fem P2 tetrahedra vs the Fourier harmonics.

Oracle: the spectrum of an axisymmetric body is the union over n of its harmonic-n spectra,
each n >= 1 mode counted twice (cos/sin partners). A 3-D solid model of the same tube, built and
assembled independently here (standard 3-D elasticity, Cartesian, no Fourier expansion),
must reproduce the union for n = 0..3 within 1 % below the first n = 4 mode.

Conforming elements converge from above, and the coarse 3-D mesh (not the 2-D one) carries the
discretisation error here, so the 3-D frequencies must also lie above the harmonic ones. The
reduced form (CAVITYROM_REDUCED) uses a 32-element circumference and allows 2 % (its P2
tetrahedra are 1-2 % stiff on the n = 2, 3 shell modes; the full form is within 0.75 %).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from scipy.sparse.linalg import eigsh
from skfem import Basis, BilinearForm, ElementTetP2, ElementVector, MeshTet, MeshTet2, asm
from skfem.helpers import ddot, dot, sym_grad, trace

from cavityrom.config import MaterialConfig
from cavityrom.fem import assemble, solve_modes, tube_mesh

REDUCED = bool(os.environ.get("CAVITYROM_REDUCED"))
NIOBIUM = MaterialConfig(youngs_modulus_gpa=104.9, poisson_ratio=0.397, density_kg_m3=8570.0)
A_IN, T, L = 0.03, 0.01, 0.1  # thick short tube: n = 2, 3 shell modes lowest, n = 4 far above


def cylinder_tet_mesh(a, t, length, nr, nth, nz) -> MeshTet2:
    """Quadratic tetrahedra of a tube; mid-edge nodes placed on the exact cylinders."""
    base = MeshTet.init_tensor(np.linspace(a, a + t, nr + 1), np.linspace(0, 2 * np.pi, nth + 1),
                               np.linspace(0, length, nz + 1))
    r, th, z = base.p
    xyz = np.array([r * np.cos(th), r * np.sin(th), z])
    key = np.round(xyz / (1e-9 * (a + t + length))).astype(np.int64)
    _, first, inverse = np.unique(key, axis=1, return_index=True, return_inverse=True)
    lin = MeshTet(np.ascontiguousarray(xyz[:, first]), inverse.ravel()[base.t])  # close θ = 2π
    doflocs = MeshTet2.from_mesh(lin).doflocs.copy()
    radius = np.hypot(lin.p[0], lin.p[1])
    mid = doflocs[:, lin.p.shape[1]:]
    r_mid = 0.5 * (radius[lin.edges[0]] + radius[lin.edges[1]])
    angle = np.arctan2(mid[1], mid[0])
    mid[0], mid[1] = r_mid * np.cos(angle), r_mid * np.sin(angle)
    return MeshTet2(doflocs, lin.t)


def solid_frequencies(mesh: MeshTet2, count: int) -> np.ndarray:
    E, nu, rho = NIOBIUM.youngs_modulus_pa, NIOBIUM.poisson_ratio, NIOBIUM.density_kg_m3
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))

    @BilinearForm
    def stiffness(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return lam * trace(eu) * trace(ev) + 2 * mu * ddot(eu, ev)

    @BilinearForm
    def mass(u, v, w):
        return rho * dot(u, v)

    basis = Basis(mesh, ElementVector(ElementTetP2()))
    w2 = eigsh(asm(stiffness, basis), count + 6, asm(mass, basis), sigma=-(2 * np.pi) ** 2,
               which="LM", return_eigenvectors=False)
    f = np.sort(np.sqrt(np.abs(w2)) / (2 * np.pi))
    assert np.all(f[:6] < 1e-3 * f[6])  # six rigid-body modes in 3-D
    return f[6:]


@pytest.mark.slow
def test_solid_tetrahedra_match_union_of_harmonics(verification):
    """Oracle: 3-D P2 tetrahedral model (independent assembly) = union of harmonics n = 0..3,
    n >= 1 counted twice, within 1 % (2 % on the reduced mesh when CAVITYROM_REDUCED is set)."""
    nr, nth, nz, count, rtol = (2, 32, 6, 12, 2e-2) if REDUCED else (2, 48, 12, 24, 1e-2)
    f3d = solid_frequencies(cylinder_tet_mesh(A_IN, T, L, nr, nth, nz), count)
    mesh, facets = tube_mesh(A_IN, T, L, n_radial=4, n_axial=40)
    union = []
    for n in range(5):
        sol = solve_modes(assemble(mesh, facets, NIOBIUM, n), "free-free", 10)
        f = sol.frequencies_hz[~sol.rigid]
        if n == 4:
            f_cut = f[0]
        else:
            union.extend(np.repeat(f, 1 if n == 0 else 2))
    union = np.sort(union)
    union = union[union < f_cut]
    k = min(count, union.size)
    assert k >= 12
    error = f3d[:k] / union[:k] - 1
    assert np.all(error > -1e-3), error      # upper bound (2-D error is ~1e-4)
    assert np.all(error < rtol), error
    verification(f"independent 3-D model, first {k} frequencies of a tube", "scikit-fem P2 tetrahedra vs union of n = 0..3",
                 np.max(np.abs(error)), f"< {rtol:.0%} relative (> -0.1 %)")
