"""The shifted-Lanczos FE harmonic response against one direct LU per frequency (issue 14).

Oracle: the direct sparse solve of (K − w²M + i w D) x = f (the method the ROM check used
before), and the fallback path (every Krylov solution refused) which must equal it exactly.
"""

import numpy as np
import pytest

from cavityrom.config import default_config
from cavityrom.fem import assemble, solve_modes, tube_mesh
from cavityrom.rom import boundary
from cavityrom.rom.boundary import actuator_load_vector, harmonic_response, sensor_row


@pytest.fixture(scope="module")
def rod():
    mesh, facets = tube_mesh(0.039, 0.0028, 0.6, n_radial=2, n_axial=120)
    return assemble(mesh, facets, default_config().material, 0)


@pytest.mark.parametrize("bc", ["fixed-free", "free-free"])
def test_krylov_response_equals_direct_solves(rod, bc):
    """200 frequencies through the first 4 resonances (mass- and stiffness-proportional
    damping): |y_krylov / y_direct − 1| < 1e-6 at every one, resonance peaks included."""
    sol = solve_modes(rod, bc, 6)
    f_el = sol.frequencies_hz[~sol.rigid]
    freqs = np.geomspace(f_el[0] / 10, f_el[3] * 1.05, 200)
    freqs = np.union1d(freqs, f_el[:4])          # exactly on the resonances, too
    kwargs = dict(mass_damping_per_s=2 * 1e-3 * 2 * np.pi * f_el[0], stiffness_damping_s=1e-8)
    f, s = actuator_load_vector(rod, bc), sensor_row(rod)
    ours = harmonic_response(rod, bc, f, s, freqs, **kwargs)
    direct = harmonic_response(rod, bc, f, s, freqs, method="direct", **kwargs)
    np.testing.assert_allclose(ours, direct, rtol=1e-6)


def test_refused_krylov_solutions_are_solved_directly(rod, monkeypatch):
    """With the backward-error bound at 0 every Krylov solution is refused: the result is
    the direct one, bit for bit."""
    f, s = actuator_load_vector(rod, "fixed-free"), sensor_row(rod)
    freqs = np.linspace(50.0, 3000.0, 12)
    direct = harmonic_response(rod, "fixed-free", f, s, freqs, method="direct")
    monkeypatch.setattr(boundary, "KRYLOV_BACKWARD_ERROR", 0.0)
    np.testing.assert_array_equal(harmonic_response(rod, "fixed-free", f, s, freqs), direct)
