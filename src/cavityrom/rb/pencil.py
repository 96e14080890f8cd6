"""Rayleigh-Ritz on a reduced basis for one pencil (K, M), with residual error estimates.

For a symmetric pencil K φ = λ M φ (M positive definite) and a basis V of the trial space (full
dof vectors, zero on the clamped dofs), the Ritz pairs solve Vᵀ K V y = θ Vᵀ M V y; the Ritz
vector x = V y (xᵀ M x = 1) has the residual r = K x − θ M x on the free dofs. The Ritz values
bound the eigenvalues from above, θ_j ≥ λ_j (Courant-Fischer): the frequencies of a reduced basis
are never too low.

The estimate (:func:`eigenvalue_estimates`) works on the shifted pencil K̃ = K − σM (σ < 0, so
that free-free is definite; θ̃ = θ − σ) in the energy dual norm ‖r‖_{K̃⁻¹} = (rᵀ K̃⁻¹ r)^½. For
the operator K̃⁻¹M, self-adjoint in the K̃ inner product, with eigenvalues 1/λ̃:

- some eigenvalue lies within ε = ‖r‖_{K̃⁻¹}/√θ̃ of θ̃, relatively (Bauer-Fike);
- if the relative gap δ to the other eigenvalues is known, the error is at most ε²/δ
  (Kato-Temple), the quadratic bound that makes the estimate sharp.

Two things are not known exactly and make the estimate asymptotically rigorous (exact as the
basis converges), not a bound: K̃⁻¹ is the *nominal* factor scaled by E_nom/E (exact for a
change of E, approximate for a change of geometry), and δ is taken from the neighbouring Ritz
values of the same decoupled block (at n = 0 the torsional and the longitudinal/radial fields
do not couple). The estimate is min(ε, ε²/δ) on λ̃; on the frequency f ∝ √λ it is
1/√(1 − η) − 1 ≈ η/2 (:func:`frequency_estimate`).

A basis that misses an eigenvector entirely (a mode that none of its snapshots resembles) is
not detected by residuals: the Ritz values then skip that eigenvalue. The offline greedy and
the snapshot margin (:data:`cavityrom.rb.model.SNAPSHOT_MARGIN`) guard against it.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["m_orthonormalise", "RitzPairs", "ritz_pairs", "eigenvalue_estimates",
           "frequency_estimate", "ORTHO_DROP", "GRAM_DROP"]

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


def eigenvalue_estimates(dual: np.ndarray, shifted: np.ndarray, others: np.ndarray,
                         block: np.ndarray, others_block: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Relative error estimates of shifted Ritz values (module docstring): min(ε, ε²/δ).

    Parameters
    ----------
    dual : (k,) array
        ‖r‖²_{K̃⁻¹} of each Ritz pair's residual.
    shifted : (k,) array
        Its shifted Ritz value θ̃ = θ − σ > 0.
    others : (m,) array
        The shifted Ritz values of the basis, ``shifted`` among them (its first k).
    block, others_block : bool arrays
        The decoupled block of each (a gap is taken within a block only).

    Returns
    -------
    eta : (k,) array
        The estimated relative error of each θ̃.
    eps : (k,) array
        ε = ‖r‖_{K̃⁻¹}/√θ̃, the relative residual (the linear bound).
    """
    eps = np.sqrt(np.clip(dual, 0.0, None) / shifted)
    gap = np.full(shifted.size, np.inf)
    for j in range(shifted.size):
        same = np.flatnonzero(others_block == block[j])
        same = same[same != j]
        if same.size:
            gap[j] = np.min(np.abs(1.0 - shifted[j] / others[same]))
    return np.minimum(eps, eps**2 / gap), eps


def frequency_estimate(eta: np.ndarray) -> np.ndarray:
    """Relative frequency error from a relative eigenvalue error η: 1/√(1 − η) − 1 (inf for η ≥ 1)."""
    eta = np.asarray(eta, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(eta < 1.0, 1.0 / np.sqrt(np.clip(1.0 - eta, 1e-300, None)) - 1.0, np.inf)
