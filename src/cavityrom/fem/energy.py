"""The stiffness energy xᵀK(n)x of many dof vectors as a sum of non-negative terms.

The frequencies of the lowest modes are their Rayleigh quotients ω² = φᵀKφ / φᵀMφ. Formed with
the assembled K, the numerator cancels: Kφ of a low mode is ω²Mφ, far below the size of K's
entries times φ's, so every row of Kφ carries a round-off of about ε‖K‖‖φ‖ and the quotient is
fixed only to ε‖K‖ / (ω²‖M‖) relative (about 1e-7 for the 5.6 Hz bending mode of the default
cavity). The same energy summed over the quadrature points of the stiffness,

    φᵀK(n)φ = c_n Σ_e Σ_q w_q r_q ε_qᵀ D ε_q + Σ_s k_s (a_sᵀφ)²,                         (1)

with ε_q = (A + n B) F_q the engineering strains of harmonic n at point q
(:data:`~cavityrom.fem.forms.STRAIN_A`, :data:`~cavityrom.fem.forms.STRAIN_B`; F_q the scalar
quantities (U, ∂_r U, ∂_z U, U/r) of each component), c_n the θ-integral
(:func:`~cavityrom.fem.forms.harmonic_weight`) and the rank-one terms k_s a_s a_sᵀ of the end
springs (:mod:`cavityrom.fem.springs`), is a sum of non-negative terms: with D = LLᵀ
(Cholesky; D is positive definite for any admissible material) each density is a sum of squares,

    ε_qᵀ D ε_q = ‖Lᵀ ε_q‖².                                                                (2)

Its float64 value is correct to a few ε of itself (the strains cancel only to first order, the
sum not at all; measured against long double on the default cavity), whatever ‖K‖. The points
and weights are those of the assembly (:class:`~cavityrom.fem.system.FourierOperators`), so (1)
is the assembled φᵀKφ in exact arithmetic.

The n-free part of y_q = √(w_q r_q) Lᵀ ε_q is stored as one dense matrix per element, the same for
every harmonic (the harmonic enters only through U/r), so the energies of all modes of one
(support, harmonic) pair cost one batched product with the gathered element vectors.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .forms import STRAIN_A, STRAIN_B, elasticity_matrix, harmonic_weight

__all__ = ["StrainEnergy", "RankOneStiffness"]

#: vectors evaluated together (bounds the work array: 6 values per point per vector)
BLOCK = 16
#: elements evaluated together (a few MB of work arrays, reused from chunk to chunk)
CHUNK = 512


class RankOneStiffness(NamedTuple):
    """A stiffness k a aᵀ on a few dofs (an end spring, :mod:`cavityrom.fem.springs`).

    ``dofs`` are the indices where a is non-zero and ``row`` its values there.
    """

    stiffness: float
    dofs: np.ndarray
    row: np.ndarray

    def matrix(self, ndof: int) -> sp.csr_matrix:
        """k a aᵀ as an (ndof, ndof) sparse matrix (N/m)."""
        rows, cols = np.meshgrid(self.dofs, self.dofs, indexing="ij")
        vals = self.stiffness * np.outer(self.row, self.row)
        return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(ndof, ndof))

    def energy(self, X: np.ndarray) -> np.ndarray:
        """k (aᵀx)² of each column of X: the spring term of eq. (1), non-negative."""
        return self.stiffness * (self.row @ X[self.dofs]) ** 2


class StrainEnergy:
    """c_n Σ_q w_q r_q ε_qᵀ D ε_q of eq. (1) (module docstring) for blocks of dof vectors.

    With D = LLᵀ (Cholesky; D is positive definite for any admissible material), each point's
    density is ‖Lᵀε_q‖², so the energy is c_n times the sum of the squares of

        y_q = √(w_q r_q) Lᵀ (A + n B) F_q,

    computed element by element: y_e = D_A,e x_e + n Lᵀ B F_e, with D_A,e (6Q × 18) the n-free
    part stored for every element (the point weights and Lᵀ folded in) and the n part, which
    holds only U/r (:data:`~cavityrom.fem.forms.STRAIN_B`), from the stored √(w r) φ_a / r.
    The squares are summed per element, then pairwise over the elements: every term is
    non-negative, so the sum does not cancel.

    Parameters
    ----------
    nodes : (nloc, E) int array
        Scalar P2 node of each local function of each element; the vector dofs are interleaved,
        dof = 3·node + component (as :class:`~cavityrom.fem.system.FourierOperators` checks).
    phi, dr, dz : (nloc, E, Q) arrays
        Scalar basis values and their r and z derivatives at the quadrature points.
    r, dx : (E, Q) arrays
        Radius and quadrature weight times Jacobian at the points.
    youngs_modulus_pa, poisson_ratio : float
        The isotropic material of the stiffness.
    ndof : int
        Length of the dof vectors (3 × scalar nodes).

    Examples
    --------
    >>> from cavityrom.config import default_config
    >>> from cavityrom.fem import assemble, tube_mesh
    >>> mesh, facets = tube_mesh(0.039, 0.0028, 0.3, n_radial=1, n_axial=10)
    >>> system = assemble(mesh, facets, default_config().material, harmonic=1)
    >>> x = np.random.default_rng(0).standard_normal((system.ndof, 2))
    >>> e = system.stiffness_energy(x)
    >>> bool(np.allclose(e, np.einsum("ik,ik->k", x, system.K @ x), rtol=1e-12))
    True
    """

    def __init__(self, nodes: np.ndarray, phi: np.ndarray, dr: np.ndarray, dz: np.ndarray,
                 r: np.ndarray, dx: np.ndarray, youngs_modulus_pa: float, poisson_ratio: float,
                 ndof: int):
        if np.any(STRAIN_B[..., :3]):
            raise NotImplementedError("the n part of the strains must hold U/r only")
        nloc, ne = nodes.shape
        nq = phi.shape[2]
        self.ndof = int(ndof)
        Lt = np.linalg.cholesky(elasticity_matrix(youngs_modulus_pa, poisson_ratio)).T
        G = np.stack([phi, dr, dz, phi / r]) * np.sqrt(r * dx)[None, None]   # (4, nloc, E, Q)
        WA = np.einsum("st,tcf->scf", Lt, STRAIN_A)                           # (6, 3, 4)
        DA = (WA.reshape(18, 4) @ G.reshape(4, -1)).reshape(6, 3, nloc, ne, nq)
        #: (E, 6Q, 18): rows (strain s, point q), columns (component c, local node a)
        self.DA = np.ascontiguousarray(DA.transpose(3, 0, 4, 1, 2)).reshape(ne, 6 * nq, 3 * nloc)
        #: (6, 3): Lᵀ B, the n part of y from U_c / r
        self.WB = Lt @ STRAIN_B[:, :, 3]
        #: (E, Q, nloc): √(w r) φ_a / r
        self.over_r = np.ascontiguousarray(G[3].transpose(1, 2, 0))
        #: (E, 18): the dof of each local column (c, a)
        self.dofs = (3 * nodes.T[:, None, :] + np.arange(3)[None, :, None]).reshape(ne, 3 * nloc)

    def _strains(self, block: np.ndarray, part: slice, n: int) -> np.ndarray:
        """y of eq. (2) at the points of the elements ``part`` for the columns of ``block``:
        (elements, 6Q, k)."""
        ne, rows, cols = self.DA.shape
        nq, nloc = rows // 6, cols // 3
        k = block.shape[1]
        Xe = block[self.dofs[part]]                               # (e, 18, k)
        Y = np.matmul(self.DA[part], Xe)                          # (e, 6Q, k)
        if n:   # + n Lᵀ B F: U_c / r at the points, (e, 3, Q, k), mixed by Lᵀ B
            V = np.matmul(self.over_r[part, None], Xe.reshape(-1, 3, nloc, k))
            Y += np.matmul(n * self.WB, V.reshape(-1, 3, nq * k)).reshape(Y.shape)
        return Y

    def gram(self, X: np.ndarray, n: int, W: np.ndarray | None = None) -> np.ndarray:
        """XᵀK(n)X (without springs) as c_n Σ_e Y_eᵀY_e: the Gram matrix of the columns of ``X``
        in the strain energy, a sum of positive semi-definite element terms (XᵀK(n)W with ``W``).

        The assembled K cancels in XᵀKX as in xᵀKx (module docstring): for a reduced basis of
        low modes its entries would be fixed only to about 1e-7 of the lowest Ritz value. The
        strains y of eq. (2) do not cancel, so this Gram gives every Ritz value of the basis to
        a few ε of itself (:mod:`cavityrom.rb`).

        Parameters
        ----------
        X : (ndof, k) array
        n : int
            Fourier harmonic of the strains.
        W : (ndof, l) array, optional
            Other columns (default ``X``).

        Returns
        -------
        (k, l) array
        """
        blocks = []
        for A in (X, X if W is None else W):
            A = np.asarray(A, dtype=float)
            if A.ndim != 2 or A.shape[0] != self.ndof:
                raise ValueError(f"expected an ({self.ndof}, k) block, got shape {A.shape}")
            blocks.append(np.ascontiguousarray(A))
        out = np.zeros((blocks[0].shape[1], blocks[1].shape[1]))
        for e in range(0, self.DA.shape[0], CHUNK):
            part = slice(e, e + CHUNK)
            Y = self._strains(blocks[0], part, n).reshape(-1, out.shape[0])
            Z = Y if W is None else self._strains(blocks[1], part, n).reshape(-1, out.shape[1])
            out += Y.T @ Z
        if W is None:
            out = 0.5 * (out + out.T)
        return harmonic_weight(n) * out

    def __call__(self, X: np.ndarray, n: int) -> np.ndarray:
        """c_n Σ_q w_q r_q ε_qᵀ D ε_q (eq. 1 without the springs) of each column of ``X``.

        Parameters
        ----------
        X : (ndof,) or (ndof, k) array
            Full-length dof vectors.
        n : int
            Fourier harmonic of the strains.

        Returns
        -------
        float or (k,) array
            Twice the strain energy of each vector (N/m per unit amplitude²), a sum of
            non-negative terms.
        """
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            return float(self(X[:, None], n)[0])
        if X.shape[0] != self.ndof:
            raise ValueError(f"vectors of length {X.shape[0]}, not {self.ndof} dofs")
        ne = self.DA.shape[0]
        out = np.empty(X.shape[1])
        for start in range(0, X.shape[1], BLOCK):
            block = np.ascontiguousarray(X[:, start:start + BLOCK])
            k = block.shape[1]
            per_element = np.empty((k, ne))
            for e in range(0, ne, CHUNK):      # chunks: the work arrays stay small and reused
                part = slice(e, e + CHUNK)
                Y = self._strains(block, part, n)
                per_element[:, part] = np.einsum("eqk,eqk->ke", Y, Y)    # squares: >= 0
            out[start:start + k] = per_element.sum(axis=1)                # pairwise over elements
        return harmonic_weight(n) * out
