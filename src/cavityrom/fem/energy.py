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
springs (:mod:`cavityrom.fem.springs`), is a sum of non-negative terms: each density is written

    ε_qᵀ D ε_q = κ tr(ε)² + 2μ Σ_{i<=3} (ε_i − tr(ε)/3)² + μ (γ_rz² + γ_zθ² + γ_rθ²),        (2)

κ = λ + 2μ/3 > 0 the bulk modulus (the deviatoric split keeps every term non-negative for any
admissible Poisson ratio). Its float64 value is correct to a few ε of itself (measured 1.6e-14
against long double on the default cavity), whatever ‖K‖. The points and weights are those of
the assembly (:class:`~cavityrom.fem.system.FourierOperators`), so (1) is the assembled φᵀKφ in
exact arithmetic.

One sparse operator S, built once per mesh, evaluates (U, ∂_r U, ∂_z U) of the three components
of a block of vectors at every quadrature point (the same for every harmonic: the harmonic only
enters the strain combination), so the energies of all modes of one (support, harmonic) pair
cost one sparse product and a few array operations.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .forms import STRAIN_A, STRAIN_B, harmonic_weight, lame_parameters

__all__ = ["StrainEnergy", "RankOneStiffness"]

#: vectors evaluated together (bounds the work arrays: 9 values per point per vector)
BLOCK = 8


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
                 r: np.ndarray, dx: np.ndarray, youngs_modulus_pa: float, poisson_ratio: float):
        nloc, ne = nodes.shape
        npts = ne * phi.shape[2]
        self.nodes = int(nodes.max()) + 1
        self.points = npts
        point = np.arange(npts).reshape(ne, -1)                        # (E, Q)
        rows = np.arange(3)[:, None, None, None] * npts + point[None, None]
        cols = np.broadcast_to(nodes[None, :, :, None], rows.shape[:1] + phi.shape)
        rows = np.broadcast_to(rows, cols.shape)
        values = np.stack([phi, dr, dz])                               # (3, nloc, E, Q)
        #: rows f·P + p (f in U, ∂_r U, ∂_z U; p the point), one column per scalar node
        self.S = sp.csr_matrix((values.ravel(), (rows.ravel(), cols.ravel())),
                               shape=(3 * npts, self.nodes))
        self.inv_r = 1.0 / np.asarray(r).ravel()
        self.weight = np.asarray(r).ravel() * np.asarray(dx).ravel()  # w_q r_q > 0
        lam, self.mu = lame_parameters(youngs_modulus_pa, poisson_ratio)
        self.bulk = lam + 2.0 * self.mu / 3.0

    def __call__(self, X: np.ndarray, n: int) -> np.ndarray:
        """c_n Σ_q w_q r_q ε_qᵀ D ε_q (eq. 1 without the springs) of each column of ``X``.

        Parameters
        ----------
        X : (ndof,) or (ndof, k) array
            Full-length dof vectors (ndof = 3 × scalar nodes).
        n : int
            Fourier harmonic of the strains.

        Returns
        -------
        float or (k,) array
            Twice the strain energy of each vector (J per unit amplitude², N/m), each a sum of
            non-negative terms (eq. 2), summed pairwise.
        """
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            return float(self(X[:, None], n)[0])
        if X.shape[0] != 3 * self.nodes:
            raise ValueError(f"vectors of length {X.shape[0]}, not {3 * self.nodes} dofs")
        C = STRAIN_A + n * STRAIN_B                                    # (strain, component, f)
        terms = list(zip(*np.nonzero(C)))
        out = np.empty(X.shape[1])
        P = self.points
        for start in range(0, X.shape[1], BLOCK):
            block = X[:, start:start + BLOCK]
            k = block.shape[1]
            # (U, ∂_r U, ∂_z U) of component c of vector j at point p: F[f, p, c, j]
            F = (self.S @ block.reshape(self.nodes, 3 * k)).reshape(3, P, 3, k)
            over_r = F[0] * self.inv_r[:, None, None]                   # U/r
            eps = np.zeros((6, P, k))
            for s, c, f in terms:
                eps[s] += C[s, c, f] * (over_r[:, c] if f == 3 else F[f, :, c])
            tr = eps[0] + eps[1] + eps[2]
            density = self.bulk * tr ** 2 + self.mu * (
                2.0 * ((eps[:3] - tr / 3.0) ** 2).sum(axis=0) + (eps[3:] ** 2).sum(axis=0))
            # every term >= 0: pairwise sums along the contiguous axis, no cancellation
            out[start:start + k] = (np.ascontiguousarray(density.T) * self.weight).sum(axis=1)
        return harmonic_weight(n) * out
