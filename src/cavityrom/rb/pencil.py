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
1/√(1 − η) − 1 ≈ η/2 (:func:`frequency_estimate`). Ritz values closer to each other than their
residuals resolve (the longitudinal passband of a nine-cell cavity) form a cluster C whose
members share the quadratic bound Σ_C ε²/δ_C with the gap δ_C to the rest of the spectrum
(Mathias 1998, *Quadratic residual bounds for the Hermitian eigenvalue problem*, SIAM J. Matrix
Anal. Appl. 19), instead of falling back to the linear ε.

A basis that misses an eigenvector entirely (a mode that none of its snapshots resembles) is
not detected by residuals: the Ritz values then skip that eigenvalue. The offline greedy and
the snapshot margin (:data:`cavityrom.rb.model.SNAPSHOT_MARGIN`) guard against it.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["m_orthonormalise", "m_orthonormal_extension", "RitzPairs", "ritz_pairs", "eigenvalue_estimates",
           "frequency_estimate", "ORTHO_DROP", "GRAM_DROP"]

#: Ritz values closer (relatively) than this many times their linear estimates form a cluster
#: with one quadratic bound (:func:`eigenvalue_estimates`)
CLUSTER_FACTOR = 10.0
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


def m_orthonormal_extension(V: np.ndarray, W: np.ndarray, M) -> np.ndarray:
    """New columns that extend the M-orthonormal ``V`` by the span of ``W``, ``V`` unchanged.

    As :func:`m_orthonormalise` for a ``V`` already orthonormal in M (the nominal mass of a
    reduced model, whose projections are kept term by term and so must not change): ``W``
    M-orthogonalised against ``V`` twice, then made M-orthonormal, leaving out directions whose
    M-norm fell below :data:`ORTHO_DROP` of the column's own.

    Returns
    -------
    (n, k') array
    """
    W = np.array(W, dtype=float)
    norms0 = np.sqrt(np.clip(np.einsum("ik,ik->k", W, M @ W), 0.0, None))
    W = W[:, norms0 > 0] / norms0[norms0 > 0]
    if W.shape[1] == 0:
        return W
    MV = M @ V if V.shape[1] else None
    for _ in range(2):
        if MV is not None:
            W = W - V @ (MV.T @ W)
    MW = M @ W
    lam, Q = np.linalg.eigh(0.5 * (W.T @ MW + (W.T @ MW).T))
    keep = lam > ORTHO_DROP ** 2
    W = W @ (Q[:, keep] / np.sqrt(lam[keep]))
    if MV is not None and W.shape[1]:     # a last pass: the Gram step may reintroduce round-off
        W = W - V @ (MV.T @ W)
        L = np.linalg.cholesky(W.T @ (M @ W))
        W = scipy.linalg.solve_triangular(L, W.T, lower=True).T
    return W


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
    eta = eps.copy()
    k = shifted.size
    for b in np.unique(block):
        mine = np.flatnonzero(block == b)                 # the kept pairs of this block, ascending
        rest = np.flatnonzero(others_block == b)
        # clusters: neighbours closer than their residuals resolve share one quadratic bound
        # (Mathias 1998): every Ritz value of a cluster C is within Σ_C ε² / δ_C of an
        # eigenvalue, δ_C the relative gap from C to the nearest Ritz value outside it
        groups, current = [], [mine[0]] if mine.size else []
        for i, j in zip(mine[:-1], mine[1:]):
            if abs(1.0 - shifted[i] / shifted[j]) < CLUSTER_FACTOR * max(eps[i], eps[j]):
                current.append(j)
            else:
                groups.append(current)
                current = [j]
        if current:
            groups.append(current)
        for group in groups:
            inside = set(group)
            outside = [o for o in rest if o not in inside or o >= k]
            if not outside:
                continue
            lo, hi = shifted[group[0]], shifted[group[-1]]
            gap = min(min(abs(1.0 - lo / others[o]), abs(1.0 - hi / others[o])) for o in outside)
            if gap > 0:
                eta[group] = np.minimum(eps[group], np.sum(eps[group] ** 2) / gap)
    return eta, eps


def frequency_estimate(eta: np.ndarray) -> np.ndarray:
    """Relative frequency error from a relative eigenvalue error η: 1/√(1 − η) − 1 (inf for η ≥ 1)."""
    eta = np.asarray(eta, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(eta < 1.0, 1.0 / np.sqrt(np.clip(1.0 - eta, 1e-300, None)) - 1.0, np.inf)
