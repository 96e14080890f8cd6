"""Tests of the spectrum that reaches the top of Table 2, on plain-tube meshes (fast)."""

from __future__ import annotations

import numpy as np
import pytest

from cavityrom.compare import listing_3d
from cavityrom.compare.spectrum import covers, table2_modes
from cavityrom.config import default_config
from cavityrom.fem import compute_modes, tube_mesh


@pytest.fixture(scope="module")
def tube():
    # 1 m tube of the beam-pipe section: many bending modes below a few hundred Hz
    return tube_mesh(0.039, 0.0028, 1.0, n_radial=2, n_axial=100)


def test_count_is_extended_until_fmax_is_reached(tube):
    """Oracle: a single solve with a large count. Starting from 2 modes per (support, harmonic),
    the extended spectrum must list exactly the modes below fmax that 40 modes give, to 1e-8."""
    mesh, facets = tube
    mat = default_config().material
    fmax = 900.0
    spec = table2_modes(mesh, facets, mat, ["fixed-free", "free-free"], 2, fmax, probe_harmonic=None)
    ref = compute_modes(mesh, facets, mat, [0, 1], ["fixed-free", "free-free"], 40).modes
    for bc in ("fixed-free", "free-free"):
        for n in (0, 1):
            assert covers(spec.modes, bc, n, fmax)
        got = [e.frequency_hz for e in listing_3d(spec.modes, bc) if e.frequency_hz <= fmax]
        want = [e.frequency_hz for e in listing_3d(ref, bc) if e.frequency_hz <= fmax]
        assert len(got) == len(want) > 6
        np.testing.assert_allclose(got, want, rtol=1e-8)
    assert spec.counts["fixed-free", 1] > 2


def test_shell_harmonic_is_probed_and_kept_only_below_fmax(tube):
    """Oracle: the n = 2 spectrum of the tube itself. n = 2 is listed iff its lowest elastic
    mode lies below fmax; below, the kept n = 2 modes equal a direct n = 2 solve."""
    mesh, facets = tube
    mat = default_config().material
    low2 = min(m.frequency_hz for m in compute_modes(mesh, facets, mat, [2], ["free-free"], 2).modes
               if m.family != "rigid")
    above = table2_modes(mesh, facets, mat, ["free-free"], 4, 0.9 * low2)
    assert 2 not in above.harmonics and all(m.harmonic != 2 for m in above.modes)
    assert above.lowest_hz["free-free", 2] == pytest.approx(low2, rel=1e-9)
    below = table2_modes(mesh, facets, mat, ["free-free"], 4, 1.2 * low2)
    assert 2 in below.harmonics
    kept = sorted(m.frequency_hz for m in below.modes if m.harmonic == 2 and m.family != "rigid")
    assert kept[0] == pytest.approx(low2, rel=1e-8)
