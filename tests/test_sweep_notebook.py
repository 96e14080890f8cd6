"""Execute notebooks/03_sweeps.ipynb (coarse one-cell cavity) and check the numbers it reports.

Oracles (asserted inside the notebook too): frequencies and mass rise with the wall thickness;
the grid's nominal row equals a single scripting-API run (1e-9); the Monte Carlo mean lies within
three standard errors of the nominal frequency; the E sensitivity is f/2 * sd(E)/E (f ~ sqrt(E))
within 10 %.
"""

from __future__ import annotations

import pytest
from gallery import execute


def test_sweeps_notebook_runs_and_asserts_its_numbers(tmp_path):
    _, res = execute("03_sweeps.ipynb", tmp_path)
    assert res["grid_walls"] == pytest.approx([2.6, 2.8, 3.0]) and res["n_mc"] == 20
    for name in ("f_longitudinal_free-free_hz", "f_bending_free-free_hz"):
        r = res[name]
        assert 0 < r["sd"] < 0.05 * r["mean"]
        assert abs(r["mean"] - res["nominal"][name]) < 3 * r["sd"] / 20 ** 0.5
        assert r["e_sensitivity"] == pytest.approx(r["e_expected"], rel=0.1)
