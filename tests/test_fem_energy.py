"""Frequencies from the strain-energy Rayleigh quotient (cavityrom.fem.energy, issue 20 item 7).

Oracles: the assembled K (xᵀKx of random vectors, where nothing cancels); an extended-precision
(np.longdouble) evaluation of the reference strains of forms.py (:func:`strains`, the weak form
of the stiffness) at the same quadrature points, summed in the plain λ tr² + 2μ|ε|² + μ|γ|² form;
two solver paths (the own Lanczos and ARPACK) on the same factor.

Why not the K-based quotient in long double: the stored float64 K carries its entries' rounding,
which the quadratic form of a low mode amplifies like the product Kφ does (measured 1.2e-9 on
the bare tube's 215 Hz fixed-free bending mode, in long double as in float64), so it is no
reference at 1e-12. The long-double strain energy is: the two evaluations agree to 2.6e-15 on
every support.
"""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from cavityrom.config import default_config
from cavityrom.errors import SolverError
from cavityrom.fem import solve_modes, tube_mesh
from cavityrom.fem.forms import harmonic_weight, lame_parameters, strains
from cavityrom.fem.springs import with_end_spring
from cavityrom.fem.system import FourierOperators

MATERIAL = default_config().material
SUPPORTS = ("free-free", "fixed-free", "mid-fixed", "fixed-fixed")
LD = np.longdouble


@pytest.fixture(scope="module")
def tube():
    mesh, facets = tube_mesh(0.039, 0.0028, 0.5, n_radial=1, n_axial=40)
    return FourierOperators(mesh, facets, MATERIAL, end_mass_kg=(0.3, 0.1))


class _Field:
    """A long-double stand-in for scikit-fem's interpolated field: components and ``grad``."""

    def __init__(self, value, grad):
        self.value, self.grad = value, grad

    def __array__(self, dtype=None, copy=None):
        return self.value


def _ld_quadratic(A, x):
    """xᵀAx in long double (products and sums)."""
    A = sp.csr_matrix(A)
    xl = x.astype(LD)
    prod = A.data.astype(LD) * xl[A.indices]
    rows = np.zeros(A.shape[0], dtype=LD)
    nz = np.diff(A.indptr) > 0
    rows[nz] = np.add.reduceat(prod, A.indptr[:-1][nz])
    return xl @ rows


def _ld_strain_energy(system, phi):
    """c_n ∫ εᵀDε r dA of ``phi`` in long double from forms.strains at the assembly's points."""
    b, n = system.basis, system.harmonic
    lam, mu = (LD(v) for v in lame_parameters(MATERIAL.youngs_modulus_pa, MATERIAL.poisson_ratio))
    r = np.asarray(b.global_coordinates())[0].astype(LD)
    p, dofs = phi.astype(LD), b.element_dofs
    value = sum(p[dofs[j]][None, :, None] * np.asarray(b.basis[j][0], dtype=LD)
                for j in range(b.Nbfun))
    grad = sum(p[dofs[j]][None, None, :, None] * np.asarray(b.basis[j][0].grad, dtype=LD)
               for j in range(b.Nbfun))
    e = strains(_Field(value, grad), r, n)
    tr = e[0] + e[1] + e[2]
    density = lam * tr ** 2 + 2 * mu * (e[0] ** 2 + e[1] ** 2 + e[2] ** 2) \
        + mu * (e[3] ** 2 + e[4] ** 2 + e[5] ** 2)
    return LD(harmonic_weight(n)) * np.sum(density * r * b.dx.astype(LD))


def _ld_frequencies(system, shapes):
    """√(E/T)/2π per column: long-double strain energy (+ springs) over long-double φᵀMφ."""
    out = []
    for phi in shapes.T:
        energy = _ld_strain_energy(system, phi)
        for s in system.springs:
            energy += LD(s.stiffness) * (s.row.astype(LD) @ phi[s.dofs].astype(LD)) ** 2
        out.append(float(np.sqrt(energy / _ld_quadratic(system.M, phi)) / (2 * np.pi)))
    return np.array(out)


@pytest.mark.parametrize("n", [0, 1, 2])
def test_energy_equals_assembled_quadratic_form(tube, n):
    """Oracle: xᵀK(n)x with the assembled K for random x (no cancellation): eq. (1) is the
    same quadratic form, at the same quadrature points, for every harmonic."""
    system = tube.system(n)
    X = np.random.default_rng(n).standard_normal((system.ndof, 3))
    np.testing.assert_allclose(system.stiffness_energy(X), np.einsum("ik,ik->k", X, system.K @ X),
                               rtol=1e-12)
    assert system.stiffness_energy(X[:, 0]) == pytest.approx(X[:, 0] @ (system.K @ X[:, 0]),
                                                             rel=1e-12)


def test_end_spring_energy_is_its_rank_one_term(tube):
    """Oracle: the spring system's K (K + k a aᵀ): its energy adds k (aᵀx)² exactly as K adds
    the matrix."""
    system = with_end_spring(tube.system(0), "fixed-free", 3e8)
    X = np.random.default_rng(7).standard_normal((system.ndof, 3))
    np.testing.assert_allclose(system.stiffness_energy(X), np.einsum("ik,ik->k", X, system.K @ X),
                               rtol=1e-12)


@pytest.mark.parametrize("n", [0, 1])
def test_frequencies_equal_long_double_strain_energy(tube, n):
    """Oracle: the long-double strain energy of each returned mode over its long-double φᵀMφ
    (end masses in M; the end spring for fixed-free n = 0) equals the reported frequency to
    1e-13 on every support (measured <= 2.6e-15; the K-based values miss it by up to 1.3e-11
    here); rigid modes are reported as exactly 0."""
    for bc in SUPPORTS:
        system = with_end_spring(tube.system(n), bc, 3e8)
        sol = solve_modes(system, bc, 5)
        assert np.all(sol.frequencies_hz[sol.rigid] == 0.0)
        el = ~sol.rigid
        reference = _ld_frequencies(system, sol.shapes[:, el])
        np.testing.assert_allclose(sol.frequencies_hz[el], reference, rtol=1e-13, atol=0)
        np.testing.assert_allclose(sol.eigenvalues[el], (2 * np.pi * sol.frequencies_hz[el]) ** 2,
                                   rtol=1e-14)


def test_lanczos_and_arpack_agree_below_the_k_floor(tube):
    """Oracle: two solver paths on the same factor. The K-based Ritz values of the lowest modes
    differed by up to 2.9e-12 here (3.7e-11 on the bare tube's 215 Hz fixed-free bending mode);
    the strain-energy quotients agree to 1e-12 on every support (measured <= 7e-16)."""
    for n in (0, 1):
        for bc in SUPPORTS:
            ours = solve_modes(tube.system(n), bc, 4)
            arpack = solve_modes(tube.system(n), bc, 4, tol=1e-15)
            np.testing.assert_allclose(ours.frequencies_hz, arpack.frequencies_hz, rtol=1e-12,
                                       atol=0)


def test_without_strain_operator_the_ritz_values_stay(tube):
    """A system given without a strain operator keeps the K-based Ritz values (the two agree
    to the K floor, 1e-9 here), and a K that its strain operator does not describe is
    refused rather than reported."""
    system = tube.system(1)
    new = solve_modes(system, "fixed-free", 3)
    old = solve_modes(dataclasses.replace(system, strain_operator=None), "fixed-free", 3)
    np.testing.assert_allclose(old.frequencies_hz, new.frequencies_hz, rtol=1e-8)
    stiffer = dataclasses.replace(system, K=sp.csr_matrix(1.01 * system.K), _dof_cache={})
    with pytest.raises(SolverError, match="strain operator"):
        solve_modes(stiffer, "fixed-free", 3)
