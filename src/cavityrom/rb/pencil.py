"""Rayleigh-Ritz on a reduced basis for one pencil (K, M), with residual error estimates.

For a symmetric pencil K φ = λ M φ (M positive definite) and a basis V of the trial space (full
dof vectors, zero on the clamped dofs), the Ritz pairs solve Vᵀ K V y = θ Vᵀ M V y; the Ritz
vector x = V y (xᵀ M x = 1) has the residual r = K x − θ M x on the free dofs. With the dual norm
‖r‖_{M⁻¹} = (rᵀ M⁻¹ r)^½:

- some eigenvalue λ lies within ‖r‖_{M⁻¹} of θ (Bauer-Fike for a symmetric pencil);
- if the interval around θ of half-width δ (the gap to the other eigenvalues) holds only λ,
  |θ − λ| ≤ ‖r‖²_{M⁻¹} / δ (Kato-Temple), the quadratic bound that makes the estimate sharp.

The Ritz values bound the eigenvalues from above, θ_j ≥ λ_j (Courant-Fischer): the frequencies of
a reduced basis are never too low.

:func:`mass_dual_bound` bounds ‖r‖_{M⁻¹} without a solve with M: the element mass matrices
satisfy M_e ⪰ c_e D_e (D_e their diagonal), so M ⪰ M_vol ⪰ c D_vol with c = min c_e, and
‖r‖²_{M⁻¹} ≤ rᵀ D_vol⁻¹ r / c — a rigorous bound (end masses only add to M). The gap δ is not
known; it is taken from the neighbouring Ritz values of the same decoupled block (at n = 0 the
torsional and the longitudinal/radial fields do not couple), which makes the quadratic estimate
asymptotically rigorous (exact as the basis converges), not a bound. The estimate used is the
smaller of the two, min(ε, ε²/δ) / θ, on λ; on the frequency f ∝ √λ it is
1/√(1 − η) − 1 ≈ η/2.

A basis that misses an eigenvector entirely (a mode that none of its snapshots resembles) is
not detected by residuals: the Ritz values then skip that eigenvalue. The offline greedy and
the snapshot margin (:data:`cavityrom.rb.model.SNAPSHOT_MARGIN`) guard against it.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["m_orthonormalise", "element_mass_ratio", "mass_dual_bound", "RitzPairs", "ritz_pairs",
           "frequency_estimate", "ORTHO_DROP"]

#: eigenvalues of the projected mass below this fraction of the largest are left out (Ritz)
GRAM_DROP = 1e-13
#: a new direction whose M-norm after orthogonalisation is below this fraction of its own is
#: dropped: 1e-7, above the round-off of a Gram matrix (its eigenvalues are squares, ε ≈ 1e-16);
#: a direction that small changes an eigenvalue by its square, 1e-14
ORTHO_DROP = 1e-7


def m_orthonormalise(V: np.ndarray, W: np.ndarray, M) -> np.ndarray:
    """``[V', W']``: the span of ``V`` and ``W`` as M-orthonormal columns.

    ``V`` (M-orthonormal for a nearby inner product, e.g. the mass matrix of another sample) is
    made M-orthonormal by the Cholesky factor of its Gram matrix VᵀMV. ``W`` is M-orthogonalised
    against it by block classical Gram-Schmidt, twice (Giraud et al. 2005: twice is enough), and
    its own span made M-orthonormal from the eigen-decomposition of its Gram matrix, leaving out
    directions whose M-norm fell below :data:`ORTHO_DROP` of the column's own (numerically in
    the span already). All products are BLAS-3 blocks.

    Parameters
    ----------
    V : (n, r) array
        Columns M-orthonormal for a nearby inner product (r may be 0).
    W : (n, k) array
        New directions.
    M : sparse matrix
        The inner product (symmetric positive definite on the span).

    Returns
    -------
    (n, r + k') array
    """
    W = np.array(W, dtype=float)
    norms0 = np.sqrt(np.clip(np.einsum("ik,ik->k", W, M @ W), 0.0, None))
    W = W[:, norms0 > 0]
    norms0 = norms0[norms0 > 0]
    if V.shape[1]:
        L = np.linalg.cholesky(V.T @ (M @ V))
        V = scipy.linalg.solve_triangular(L, V.T, lower=True).T
        MV = M @ V
        for _ in range(2):
            W = W - V @ (MV.T @ W)
    if W.shape[1] == 0:
        return V
    W = W / norms0           # each new column at unit M-norm before it was projected
    MW = M @ W
    lam, Q = np.linalg.eigh(0.5 * (W.T @ MW + (W.T @ MW).T))
    keep = lam > ORTHO_DROP ** 2
    W = W @ (Q[:, keep] / np.sqrt(lam[keep]))
    if V.shape[1]:           # a last pass against V: the Gram step may reintroduce round-off
        W = W - V @ (MV.T @ W)
        L = np.linalg.cholesky(W.T @ (M @ W))
        W = scipy.linalg.solve_triangular(L, W.T, lower=True).T
    return np.column_stack([V, W]) if V.shape[1] else W


def element_mass_ratio(element_mass: np.ndarray) -> float:
    """c = min over elements of λ_min(D_e^-½ M_e D_e^-½), so that M_e ⪰ c D_e (module docstring).

    Parameters
    ----------
    element_mass : (E, nloc, nloc) array
        The scalar element mass matrices (each component of the vector mass repeats them).

    Returns
    -------
    float
        In (0, 1]; 1/4 … 1/5 for P2 triangles.
    """
    d = np.sqrt(np.einsum("eaa->ea", element_mass))
    scaled = element_mass / (d[:, :, None] * d[:, None, :])
    return float(np.linalg.eigvalsh(scaled)[:, 0].min())


def mass_dual_bound(residual: np.ndarray, diagonal: np.ndarray, ratio: float) -> np.ndarray:
    """Upper bounds of ‖r‖_{M⁻¹} per column: (rᵀ D⁻¹ r / c)^½ (:func:`element_mass_ratio`)."""
    return np.sqrt(np.einsum("ik,ik->k", residual, residual / diagonal[:, None]) / ratio)


class RitzPairs:
    """Ritz values ``theta`` (ω², ascending) of a basis V and their coefficients ``Y``
    (x = V y, xᵀMx = 1); the first ``keep`` Ritz vectors ``X`` (full length) with ``KX`` and
    ``MX`` for their residuals; ``V`` and ``MV`` for reduced quantities of the others."""

    def __init__(self, theta, Y, X, KX, MX, V, MV):
        self.theta, self.Y, self.X, self.KX, self.MX, self.V, self.MV = theta, Y, X, KX, MX, V, MV

    def component_share(self, dofs: np.ndarray) -> np.ndarray:
        """Kinetic-energy share yᵀ V_cᵀ M V_c y of every Ritz pair on the dofs ``dofs`` of one
        component (M is component-diagonal, so (MV)_c = M_cc V_c)."""
        G = self.V[dofs].T @ self.MV[dofs]
        return np.einsum("ik,ij,jk->k", self.Y, 0.5 * (G + G.T), self.Y)


def ritz_pairs(K, M, V: np.ndarray, keep: int | None = None) -> RitzPairs:
    """Rayleigh-Ritz of the pencil (K, M) on the columns of ``V`` (zero on clamped dofs).

    The projected pencil is reduced to a standard one on an M-orthonormal basis of the span
    (from the projected mass, leaving out numerically dependent directions: :data:`GRAM_DROP`)
    and solved by LAPACK's symmetric driver. K V and M V are formed once; the first ``keep``
    Ritz vectors (default all) are formed in full with K x and M x, so a residual costs no
    further sparse product.
    """
    KV, MV = K @ V, M @ V
    Kr, Mr = V.T @ KV, V.T @ MV
    lam, Q = np.linalg.eigh(0.5 * (Mr + Mr.T))
    good = lam > GRAM_DROP * lam[-1]
    T = Q[:, good] / np.sqrt(lam[good])
    theta, Z = np.linalg.eigh(T.T @ (0.5 * (Kr + Kr.T)) @ T)
    Y = T @ Z
    Yk = Y if keep is None else Y[:, :keep]
    return RitzPairs(theta, Y, V @ Yk, KV @ Yk, MV @ Yk, V, MV)


def frequency_estimate(eta: np.ndarray) -> np.ndarray:
    """Relative frequency error from a relative eigenvalue error η: 1/√(1 − η) − 1 (inf for η ≥ 1)."""
    eta = np.asarray(eta, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(eta < 1.0, 1.0 / np.sqrt(np.clip(1.0 - eta, 1e-300, None)) - 1.0, np.inf)
