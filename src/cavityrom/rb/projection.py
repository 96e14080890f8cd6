"""The reduced operators of one (support, harmonic) term by term, and their mesh-free Ritz solve.

For a basis V (M₀-orthonormal in the nominal mass, zero on the clamped dofs) and the terms of
:class:`cavityrom.rb.affine.AffineOperators`, :class:`ProjectedPair` keeps, per term q,

- VᵀK_qV: the block of each added set of columns from the strain energy of the term's elements
  (:meth:`StrainEnergy.gram <cavityrom.fem.energy.StrainEnergy.gram>`: no cancellation, so the
  lowest Ritz values are fixed to a few ε of themselves, not to 1e-7 as with the assembled K),
  the cross blocks with earlier columns from the assembled K (:meth:`ProjectedPair.extend`);
- VᵀM_qV, its blocks per displacement component (the kinetic-energy shares that classify a mode)
  and VᵀM_q e_z (the effective axial mass at n = 0);
- a sketch Ω L⁻¹P K_qV and Ω L⁻¹P M_qV of the residual's dual norm (Balabanov & Nouy 2019,
  *Randomized linear algebra for model reduction. Part I*, Adv. Comput. Math. 45): L Lᵀ = P X Pᵀ
  is the nominal K − σM of the pair (:meth:`BandedCholesky.whitened_rows
  <cavityrom.linalg.BandedCholesky.whitened_rows>`) and Ω a seeded Gaussian matrix of
  :data:`SKETCH_ROWS` rows. For a residual r, ‖ΩL⁻¹Pr‖²/k is a χ²_k/k multiple of
  rᵀX⁻¹r; dividing by the χ²_k quantile :data:`SKETCH_RISK` makes it an upper estimate except
  with that probability per residual (a probabilistic, not a deterministic, bound).

A sample then costs sums of these small arrays with the term weights and one dense eigenproblem
of the basis size: nothing of the mesh size (:meth:`ProjectedPair.ritz`).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import scipy.linalg
import scipy.stats

from .pencil import GRAM_DROP

__all__ = ["ProjectedPair", "ReducedRitz", "SKETCH_ROWS", "SKETCH_RISK", "sketch_factor"]

#: rows of the residual sketch
SKETCH_ROWS = 128
#: probability that one sketched dual norm falls below the true one by more than the
#: quantile factor (:func:`sketch_factor`)
SKETCH_RISK = 1e-6


@functools.lru_cache(maxsize=None)
def sketch_factor(rows: int = SKETCH_ROWS, risk: float = SKETCH_RISK) -> float:
    """k / χ²_k⁻¹(risk): the factor that makes a sketched squared dual norm an upper estimate
    except with probability ``risk``."""
    return float(rows / scipy.stats.chi2.ppf(risk, rows))


class ReducedRitz:
    """Ritz pairs of one sample from the reduced pencil.

    Attributes
    ----------
    theta : (m,) array
        The ``keep`` lowest Ritz values ω² (ascending).
    theta_all : array
        Every Ritz value of the basis (the gaps of the estimate).
    Y : (r, m) array
        Coefficients in the basis (yᵀM_r y = 1).
    dual : (m,) array
        Upper estimates of ‖r‖²_{X⁻¹} of the residuals (sketched, :func:`sketch_factor`).
    shares, shares_all : (m, 3) arrays
        Kinetic-energy shares (r, z, θ) of the kept pairs, and of every pair at n = 0 (of the
        kept ones at n >= 1).
    gamma : (m,) array or None
        φᵀM e_z (n = 0).
    """

    def __init__(self, theta, theta_all, Y, dual, shares, shares_all, gamma):
        self.theta, self.theta_all, self.Y, self.dual = theta, theta_all, Y, dual
        self.shares, self.shares_all, self.gamma = shares, shares_all, gamma


class ProjectedPair:
    """Projections of the terms of ``affine`` on the basis of one (support, harmonic).

    Parameters
    ----------
    bc : str
    n : int
    affine : AffineOperators
    free : (f,) int array
        The free dofs of the support.
    whitened : (k, ndof) array
        Ω L⁻¹P of the nominal K − σM on the free dofs, scattered to full length (zero on the
        clamped dofs).
    component_dofs : dict
        Component name -> its dofs (``r``, ``z``, ``theta``).
    ndof : int
    """

    def __init__(self, bc: str, n: int, affine: Any, free: np.ndarray, whitened: np.ndarray,
                 component_dofs: dict, ndof: int):
        self.bc, self.n, self.affine = bc, n, affine
        self.free = free
        self.whitened = whitened
        self.ndof = ndof
        comp = np.zeros(ndof, dtype=np.int64)
        for c, name in enumerate(("r", "z", "theta")):
            comp[component_dofs[name]] = c
        self._component = comp
        self.ez = np.zeros(ndof)
        self.ez[component_dofs["z"]] = 1.0
        qv, qe = len(affine.volume), len(affine.ends)
        k = whitened.shape[0]
        self.V = np.zeros((ndof, 0))
        self.K = np.zeros((qv, 0, 0))
        self.M = np.zeros((qv + qe, 0, 0))
        self.Mc = np.zeros((qv + qe, 3, 0, 0))
        self.Mz = np.zeros((qv + qe, 0))
        self.SK = np.zeros((qv, k, 0))
        self.SM = np.zeros((qv + qe, k, 0))
        #: every stiffness block from the strains (:meth:`refresh`)
        self.fresh = True

    def __getstate__(self) -> dict:
        """What a Dask worker receives: the projections, not the mesh-size basis, sketch rows or
        terms (a worker does not enrich the affine projections: :meth:`extend`)."""
        state = dict(self.__dict__)
        state.update(V=None, whitened=None, affine=None, _component=None, ez=None)
        return state

    @property
    def size(self) -> int:
        return int(self.K.shape[1])

    def _mass_terms(self):
        """(group key, dofs, matrix) of every mass term: the volume terms, then the end terms."""
        n = self.n
        for op, (_, side, _) in self.affine.volume:
            yield side, op.dofs, op.mass(n)
        for term, _ in self.affine.ends:
            yield ("end", term.side), term.dofs, term.mass(n)

    def extend(self, W: np.ndarray) -> None:
        """Append the columns ``W`` (M₀-orthonormal, M₀-orthogonal to the basis) and their
        projections on every term (the cross blocks with the old columns included)."""
        if self.V is None:
            raise RuntimeError("the projections of this pair were sent without their basis")
        W = np.asarray(W, dtype=float)
        V, n = self.V, self.n
        r, w = V.shape[1], W.shape[1]
        if w == 0:
            return
        full = np.column_stack([V, W])
        # the rows of one element group are the same for every term of it: gathered once
        rows: dict = {}

        def group(key, dofs):
            key = (key, dofs.size, hash(dofs.tobytes()))
            if key not in rows:
                comp = self._component[dofs]
                sels = [np.flatnonzero(comp == c) for c in range(3)]
                Vd = full[dofs]
                rows[key] = (Vd, [Vd[sel] for sel in sels], sels, self.whitened[:, dofs],
                             self.ez[dofs], W[dofs])
            return rows[key]

        K = np.zeros((self.K.shape[0], r + w, r + w))
        K[:, :r, :r] = self.K
        SK = np.zeros((self.SK.shape[0], self.SK.shape[1], r + w))
        SK[:, :, :r] = self.SK
        for q, (op, (_, side, _)) in enumerate(self.affine.volume):
            Vd, _, _, Wh, _, Wd = group(side, op.dofs)
            KW = op.stiffness(n) @ Wd
            # the new blocks from the assembled K, whose round-off (ε‖K‖, 1e-7 of the lowest
            # Ritz value and more) a :meth:`refresh` removes: cheap while the greedy adds columns
            block = Vd.T @ KW                                   # (r + w, w)
            K[q, :, r:] = block
            K[q, r:, :r] = block[:r].T
            K[q, r:, r:] = 0.5 * (block[r:] + block[r:].T)
            SK[q, :, r:] = Wh @ KW
        M = np.zeros((self.M.shape[0], r + w, r + w))
        M[:, :r, :r] = self.M
        Mc = np.zeros((self.M.shape[0], 3, r + w, r + w))
        Mc[:, :, :r, :r] = self.Mc
        Mz = np.zeros((self.M.shape[0], r + w))
        Mz[:, :r] = self.Mz
        SM = np.zeros((self.SM.shape[0], self.SM.shape[1], r + w))
        SM[:, :, :r] = self.SM
        for q, (key, dofs, A) in enumerate(self._mass_terms()):
            Vd, Vc, sels, Wh, ez, Wd = group(key, dofs)
            AW = A @ Wd                                         # (d, w)
            block = Vd.T @ AW                                   # (r + w, w)
            M[q, :, r:] = block
            M[q, r:, :] = block.T
            for c in range(3):
                bc_ = Vc[c].T @ AW[sels[c]]
                Mc[q, c, :, r:] = bc_
                Mc[q, c, r:, :] = bc_.T
            Mz[q, r:] = ez @ AW
            SM[q, :, r:] = Wh @ AW
        self.V, self.K, self.M, self.Mc, self.Mz, self.SK, self.SM = full, K, M, Mc, Mz, SK, SM
        self.fresh = False

    def refresh(self) -> None:
        """Every stiffness block from the strain energy (:meth:`StrainEnergy.gram
        <cavityrom.fem.energy.StrainEnergy.gram>` of the whole basis): the cross blocks that
        :meth:`extend` formed with the assembled K cancel to about 1e-7 of the lowest Ritz
        values (3.6e-7 measured on the nine-cell cavity), the strains to a few ε."""
        if self.V is None:
            raise RuntimeError("the projections of this pair were sent without their basis")
        for q, (op, _) in enumerate(self.affine.volume):
            self.K[q] = op.strain_energy.gram(self.V, self.n)
        self.fresh = True

    def ritz(self, wK: np.ndarray, wM: np.ndarray, keep: int) -> ReducedRitz:
        """The ``keep`` lowest Ritz pairs at the term weights (stiffness ``wK``, mass ``wM``: the
        volume weights, then the end weights) with their sketched residual dual norms."""
        Kr = np.tensordot(wK, self.K, axes=1)
        Mr = np.tensordot(wM, self.M, axes=1)
        lam, Q = np.linalg.eigh(0.5 * (Mr + Mr.T))
        good = lam > GRAM_DROP * lam[-1]
        T = Q[:, good] / np.sqrt(lam[good])
        theta_all, Z = scipy.linalg.eigh(T.T @ (0.5 * (Kr + Kr.T)) @ T)
        Y_all = T @ Z
        Y, theta = Y_all[:, :keep], theta_all[:keep]
        SK = np.tensordot(wK, self.SK, axes=1) @ Y          # (k, m)
        SM = np.tensordot(wM, self.SM, axes=1) @ Y
        res = SK - SM * theta
        dual = np.einsum("ik,ik->k", res, res) * (sketch_factor(res.shape[0]) / res.shape[0])
        # shares of the kept pairs; of every pair only at n = 0, where the θ share splits the
        # torsional block off for the gaps (the total is yᵀM_r y = 1)
        Yc = Y_all if self.n == 0 else Y
        Mc = np.tensordot(wM, self.Mc, axes=1)               # (3, r, r)
        parts = np.einsum("ik,cij,jk->kc", Yc, Mc, Yc)
        shares_all = parts / parts.sum(axis=1, keepdims=True)
        gamma = (np.tensordot(wM, self.Mz, axes=1) @ Y) if self.n == 0 else None
        return ReducedRitz(theta, theta_all, Y, dual, shares_all[:keep], shares_all, gamma)
