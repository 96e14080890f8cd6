"""FourierOperators, the banded factorisation and the own Lanczos solver (issue 14).

Oracles: scikit-fem's own assembly of the reference weak forms (forms.py), ARPACK on the same
matrices, the linear system itself (residual of a solve), and serial vs threaded runs.
"""

import numpy as np
import pytest
import scipy.sparse as sp
from skfem import asm

from cavityrom.config import default_config
from cavityrom.fem import compute_modes, solve_modes, tube_mesh
from cavityrom.fem.eigen import support_operators
from cavityrom.fem.forms import mass_form, stiffness_form
from cavityrom.fem.system import FourierOperators
from cavityrom.linalg import BandedCholesky, factorise

MATERIAL = default_config().material


@pytest.fixture(scope="module")
def tube():
    mesh, facets = tube_mesh(0.039, 0.0028, 0.4, n_radial=2, n_axial=80)
    return mesh, facets, FourierOperators(mesh, facets, MATERIAL)


@pytest.mark.parametrize("n", [0, 1, 2, 5])
def test_polynomial_assembly_equals_reference_forms(tube, n):
    """Oracle: scikit-fem's asm of stiffness_form/mass_form (one kernel call per basis pair)
    and K(n) = s_n (K0 + n K1 + n² K2), M(n) = s_n M1 from the vectorised element Gram
    matrices agree to round-off for every harmonic, n = 0 included (s_0 = 2)."""
    _, _, ops = tube
    K_ref = asm(stiffness_form(n, MATERIAL.youngs_modulus_pa, MATERIAL.poisson_ratio), ops.basis)
    M_ref = asm(mass_form(n, MATERIAL.density_kg_m3), ops.basis)
    system = ops.system(n)
    assert abs(system.K - K_ref).max() < 1e-12 * abs(K_ref).max()
    assert abs(system.M - M_ref).max() < 1e-12 * abs(M_ref).max()


def test_lanczos_matches_arpack(tube):
    """Oracle: ARPACK (eigsh, the fallback path, taken when a tolerance is given) on the same
    factor: frequencies agree to 1e-9 and every shape lies in the span of ARPACK's shapes of
    its frequency (M-distance < 1e-6: a shape is determined to about its residual over the gap
    to the next frequency, 4e-4 relative for the nearly degenerate mid-fixed pairs; exactly
    degenerate left/right pairs, where any basis of the pair is right, are compared as spans)."""
    _, _, ops = tube
    for n in (0, 1):
        M = ops.system(n).M
        for bc in ("free-free", "fixed-free", "mid-fixed", "fixed-fixed"):
            ours = solve_modes(ops.system(n), bc, 8)
            arpack = solve_modes(ops.system(n), bc, 8, tol=1e-15)
            np.testing.assert_allclose(ours.frequencies_hz, arpack.frequencies_hz, rtol=1e-9,
                                       atol=1e-9)
            f = arpack.frequencies_hz
            for i, fi in enumerate(ours.frequencies_hz):
                same = np.abs(f - fi) <= 1e-7 * max(fi, 1.0)
                B = arpack.shapes[:, same]
                x = ours.shapes[:, i]
                off = x - B @ (B.T @ (M @ x))
                assert np.sqrt(off @ (M @ off)) < 1e-6


def test_factorise_solves_both_paths(tube):
    """Oracle: the residual ‖A x − b‖ of the solve, for the banded Cholesky (positive shift
    below the spectrum) and for the LU fallback (a shift above the lowest mode makes K − σM
    indefinite)."""
    _, _, ops = tube
    so = support_operators(ops.system(1), "fixed-free")
    b = np.random.default_rng(0).standard_normal((so.K.shape[0], 3))
    for sigma, banded in ((-(2 * np.pi) ** 2, True), ((2 * np.pi * 400.0) ** 2, False)):
        A = so.shifted(sigma)
        lu = factorise(A)
        assert isinstance(lu, BandedCholesky) == banded
        x = lu.solve(b)
        assert np.linalg.norm(A @ x - b) < 1e-10 * np.linalg.norm(b) * max(1, abs(A).sum(1).max())
        x0 = lu.solve(b[:, 0])
        assert np.linalg.norm(A @ x0 - b[:, 0]) < 1e-10 * np.linalg.norm(b[:, 0]) * abs(A).sum(1).max()
    # a matrix given in any order and format is factorised the same
    A = sp.coo_matrix(so.shifted(-(2 * np.pi) ** 2))
    x = factorise(A).solve(b[:, 0])
    assert np.linalg.norm(A @ x - b[:, 0]) < 1e-10 * np.linalg.norm(b[:, 0]) * abs(A).sum(1).max()


def test_threads_do_not_change_results(tube):
    """Oracle: the serial run. The (harmonic, support) solves in a thread pool return the same
    modes, bit for bit (each solve is deterministic and shares only read-only caches)."""
    mesh, facets, ops = tube
    supports = ["free-free", "fixed-free", "mid-fixed"]
    serial = compute_modes(mesh, facets, MATERIAL, [0, 1], supports, 5, operators=ops, workers=1)
    threaded = compute_modes(mesh, facets, MATERIAL, [0, 1], supports, 5, workers=3)
    assert [m.frequency_hz for m in serial.modes] == [m.frequency_hz for m in threaded.modes]
    for key, X in serial.shapes.items():
        np.testing.assert_array_equal(X, threaded.shapes[key])
