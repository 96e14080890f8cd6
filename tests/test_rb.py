"""Certified reduced-basis studies (issue 22): the reduced model against its truth.

Oracles:
- the truth of the reduced model, a full FE solve (shift-invert Lanczos) on the same moved mesh:
  every reported frequency within the tolerance, and the error estimate at least the error
  (above the truth's own precision, :data:`TRUTH_FLOOR`);
- Courant-Fischer: Ritz values bound the eigenvalues from above;
- exact subspaces: a basis that holds eigenvectors gives their eigenvalues;
- the full method of ``cavityrom sweep`` on the same grid (a grid of material and end-mass
  values, where the moved mesh is the Gmsh mesh itself).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import scipy.sparse as sp

from cavityrom import load_config
from cavityrom.calibrate.parameters import config_with, parse_vary
from cavityrom.errors import InputError
from cavityrom.rb import build_reduced_model, check_tolerance
from cavityrom.rb.model import truncated
from cavityrom.rb.pencil import m_orthonormalise, ritz_pairs

TOLERANCE = 1e-6
#: CAVITYROM_FULL=1: the issue's 10-point grid; else its reduced form (conftest.py)
FULL = os.environ.get("CAVITYROM_REDUCED") != "1"
#: relative precision of the truth's frequencies (Lanczos residual and the energy quotient)
TRUTH_FLOOR = 1e-9
OVERRIDES = ["geometry.cells=1", "mesh.size_mm=2.8", "modes.count=4",
             'modes.supports=["free-free", "fixed-free"]']
BOX = ["geometry.wall_thickness_mm=2.6:3.0", "material.youngs_modulus_gpa=100:110",
       "geometry.beam_pipe_length_mm[0]=115:125", "geometry.end_mass_kg[1]=0:1"]


@pytest.fixture(scope="module")
def model():
    cfg = load_config(overrides=OVERRIDES)
    params = [parse_vary(v, cfg) for v in BOX]
    return build_reduced_model(cfg, params, TOLERANCE, training=6, max_snapshots=6, seed=1), params


def _errors(model, cfg):
    """(reduced solution, relative errors and estimates of every elastic mode vs the truth)."""
    sol = model.solve(cfg, enrich=False)
    truth = truncated(model.truth(cfg), model.count)
    errs, ests = [], []
    for key, est in sol.estimates.items():
        fr = np.array([m.frequency_hz for m in sol.modal.select(bc=key[0], harmonic=key[1])])
        ft = np.array([m.frequency_hz for m in truth.select(bc=key[0], harmonic=key[1])])
        elastic = ft > 0
        errs += list((fr[elastic] - ft[elastic]) / ft[elastic])
        ests += list(est[elastic])
    return sol, np.array(errs), np.array(ests)


def test_reduced_frequencies_within_tolerance_and_estimates_bound_errors(model, verification):
    m, params = model
    rng = np.random.default_rng(7)
    effectivities = []
    worst, lowest = 0.0, np.inf
    for _ in range(3):
        cfg = config_with(m.config, params, [p.lo + rng.random() * p.span for p in params])
        sol, err, est = _errors(m, cfg)
        assert sol.method == "reduced"
        assert np.max(np.abs(err)) <= TOLERANCE
        assert np.all(est >= np.abs(err) - TRUTH_FLOOR)
        # Courant-Fischer: never below the truth (beyond its precision)
        assert np.all(err >= -TRUTH_FLOOR)
        big = np.abs(err) > 10 * TRUTH_FLOOR
        effectivities += list(est[big] / np.abs(err[big]))
        worst, lowest = max(worst, np.max(np.abs(err))), min(lowest, err.min())
    assert effectivities and min(effectivities) >= 1.0
    verification("reduced basis, one cell, 3 samples in the box: frequency error",
                 "full FE solve (shift-invert Lanczos) on the same moved mesh", worst, f"<= {TOLERANCE:g} relative")
    verification("reduced basis: smallest effectivity (estimate / error)", "the truth's error", min(effectivities),
                 ">= 1")
    verification("reduced basis: smallest signed error (reduced - truth) / truth", "Courant-Fischer: Ritz values >= "
                 "eigenvalues", lowest, f">= -{TRUTH_FLOOR:g}")


def test_leaving_the_box_is_solved_in_full_or_certified(model, verification):
    m, params = model
    values = [p.hi + 0.2 * p.span for p in params]
    values[1] = params[1].lo - 0.2 * params[1].span
    cfg = config_with(m.config, params, values)
    before = len(m.snapshots)
    sol = m.solve(cfg)
    assert sol.method == "full" or sol.error_estimate <= TOLERANCE
    if sol.method == "full":
        assert len(m.snapshots) == before + 1
    # after enrichment the same sample is certified by the reduced model itself
    again, err, est = _errors(m, cfg)
    assert again.method == "reduced" and again.error_estimate <= TOLERANCE
    assert np.max(np.abs(err)) <= TOLERANCE
    verification("reduced basis: a sample outside the box, frequency error after enrichment",
                 "full FE solve on the same moved mesh", np.max(np.abs(err)), f"<= {TOLERANCE:g} relative")


def test_m_orthonormalise_follows_a_changed_inner_product():
    rng = np.random.default_rng(0)
    n = 40
    A = rng.standard_normal((n, n))
    M0 = sp.csr_matrix(A @ A.T + n * np.eye(n))
    M1 = sp.csr_matrix(M0.toarray() * (1 + 0.1 * rng.random((n, n))).clip(1, None))
    M1 = sp.csr_matrix(0.5 * (M1 + M1.T).toarray() + n * np.eye(n))
    V = m_orthonormalise(np.zeros((n, 0)), rng.standard_normal((n, 5)), M0)
    W = rng.standard_normal((n, 4))
    B = m_orthonormalise(V, np.column_stack([W, W[:, 0] + V[:, 1]]), M1)  # one dependent column
    assert B.shape[1] == 9
    assert np.abs(B.T @ (M1 @ B) - np.eye(9)).max() < 1e-12
    P = B @ (B.T @ (M1 @ np.column_stack([V, W])))      # the inputs lie in the span
    assert np.abs(P - np.column_stack([V, W])).max() < 1e-10


def test_ritz_pairs_recover_the_eigenvalues_of_an_invariant_subspace(verification):
    import scipy.linalg

    rng = np.random.default_rng(3)
    n = 30
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    K, M = A @ A.T + np.eye(n), B @ B.T + n * np.eye(n)
    lam, X = scipy.linalg.eigh(K, M)
    V = np.column_stack([X[:, :4], rng.standard_normal((n, 3))])
    pairs = ritz_pairs(sp.csr_matrix(K), sp.csr_matrix(M), V)
    # the four lowest are exact; the others bound the higher eigenvalues from above
    assert np.allclose(pairs.theta[:4], lam[:4], rtol=1e-10)
    assert np.all(pairs.theta[4:] >= lam[4:7] * (1 - 1e-12))
    verification("Ritz values of a basis holding 4 eigenvectors", "the exact eigenvalues (scipy.linalg.eigh)",
                 np.max(np.abs(pairs.theta[:4] / lam[:4] - 1)), "< 1e-10 relative")
    verification("Ritz values above the invariant subspace: smallest theta / lambda - 1",
                 "Courant-Fischer: upper bounds", np.min(pairs.theta[4:] / lam[4:7] - 1), ">= -1e-12")


@pytest.mark.parametrize("value", [0, -1e-6, float("nan"), float("inf"), 0.1, "x", True])
def test_tolerance_is_refused_outside_its_range(value):
    with pytest.raises(InputError, match="--rb-tolerance"):
        check_tolerance(value)


def test_sweep_list_keys_set_one_item_or_every_item():
    from cavityrom.sweep import SweepSpec, parse_sample, prepare
    from cavityrom.sweep import parse_vary as sweep_vary

    base = load_config(overrides=OVERRIDES)
    grid = SweepSpec(axes=(sweep_vary("geometry.beam_pipe_length_mm[1]=110,130"),),
                     outputs=("lowest",))
    for p in prepare(grid, base, ("lowest",)):
        g = p.config.geometry
        assert g.beam_pipe_length_mm[0] == base.geometry.beam_pipe_length_mm[0]
        assert g.beam_pipe_length_mm[1] == p.values["geometry.beam_pipe_length_mm[1]"]
    mc = SweepSpec(distributions=(parse_sample("geometry.end_mass_kg=uniform(0,1)"),), samples=2,
                   outputs=("lowest",))
    for p in prepare(mc, base, ("lowest",)):
        m = p.values["geometry.end_mass_kg"]
        assert list(p.config.geometry.end_mass_kg) == [m, m]
    with pytest.raises(InputError, match="out of range"):
        prepare(SweepSpec(axes=(sweep_vary("geometry.end_mass_kg[2]=0,1"),), outputs=("lowest",)),
                base, ("lowest",))


def test_box_of_a_sampled_key_is_its_distribution_cut_at_the_quantile():
    from scipy.stats import norm

    from cavityrom.sweep import SweepSpec, box_parameters, parse_sample
    from cavityrom.sweep.reduced import BOX_QUANTILE

    base = load_config(overrides=OVERRIDES)
    spec = SweepSpec(distributions=(parse_sample("geometry.wall_thickness_mm=normal(2.8,0.1)"),
                                    parse_sample("geometry.beam_pipe_length_mm[0]=uniform(110,130)")),
                     samples=4)
    (t, pipe) = box_parameters(spec, base)
    z = norm.ppf(1 - BOX_QUANTILE)
    assert t.lo == pytest.approx(2.8 - 0.1 * z, rel=1e-12) and t.hi == pytest.approx(2.8 + 0.1 * z, rel=1e-12)
    assert (pipe.key, pipe.item, pipe.lo, pipe.hi) == ("geometry.beam_pipe_length_mm", 0, 110.0, 130.0)


@pytest.mark.slow
def test_sweep_grid_gives_the_same_rows_full_and_reduced(tmp_path, verification):
    """A 10-point grid (5 moduli x 2 end masses; 2 x 2 in the reduced form): ``--method reduced``
    rows equal the full
    method's within the tolerance. Material and end-mass keys leave the geometry alone, so the
    full method's Gmsh mesh and the reduced model's moved mesh are the same mesh: the rows differ
    by the reduction alone."""
    from cavityrom.sweep import SweepSpec, run_sweep
    from cavityrom.sweep import parse_vary as sweep_vary

    base = load_config(overrides=OVERRIDES)
    moduli = 5 if FULL else 2     # CI: the reduced form, 2 x 2 points
    spec = SweepSpec(axes=(sweep_vary(f"material.youngs_modulus_gpa=100:110:{moduli}"),
                           sweep_vary("geometry.end_mass_kg[0]=0,0.8")), outputs=("lowest",))
    from cavityrom.sweep import reduced_model

    full = run_sweep(spec, base, tmp_path / "full", workers=1, figures=False)
    # a small offline phase (the box has no geometric key: few snapshots reach the tolerance);
    # a sample beyond it is enriched, as any row may be
    model = reduced_model(spec, base, TOLERANCE, training=4, max_snapshots=3)
    red = run_sweep(spec, base, tmp_path / "reduced", workers=1, figures=False, method="reduced",
                    rb_tolerance=TOLERANCE, model=model)
    assert len(full.points) == len(red.points) == 2 * moduli
    columns = [c for c in full.records[full.points[0].hash]["outputs"]]
    for pf, pr in zip(full.points, red.points):
        rf, rr = full.records[pf.hash], red.records[pr.hash]
        assert rr["method"] in ("reduced", "full") and rf["method"] == "full"
        assert rr["method"] == "full" or rr["error_estimate"] <= TOLERANCE
        for c in columns:
            a, b = rf["outputs"][c], rr["outputs"][c]
            assert (a is None) == (b is None), c
            if a is not None:
                assert abs(b / a - 1) <= TOLERANCE, (c, a, b)
    header = (tmp_path / "reduced" / "sweep.csv").read_text().splitlines()[0].split(",")
    assert "method" in header and "rb_error_estimate" in header
    worst = max(abs(red.records[pr.hash]["outputs"][c] / full.records[pf.hash]["outputs"][c] - 1)
                for pf, pr in zip(full.points, red.points) for c in columns
                if full.records[pf.hash]["outputs"][c] is not None)
    verification(f"sweep rows, reduced vs full method ({2 * moduli}-point grid)", "cavityrom sweep --method full",
                 worst, f"<= {TOLERANCE:g} relative")


def test_reduced_row_statics_are_the_full_statics_of_the_moved_mesh(model):
    """Oracle: the detuning stage through the graph on the moved mesh (full static solves and
    the RF mode): a reduced row's stiffness and df/dL are those numbers, to round-off."""
    from cavityrom.graph import evaluate as evaluate_stages
    from cavityrom.sweep import evaluate_reduced
    from cavityrom.sweep.outputs import stage_wants

    m, params = model
    cfg = config_with(m.config, params, [p.lo + 0.3 * p.span for p in params])
    row = evaluate_reduced(m, cfg.to_dict(), ["stiffness", "tuning"])
    assert row["error"] is None and row["method"] in ("reduced", "full")
    cavity = m.moved_cavity(cfg)
    art, _ = evaluate_stages(cfg, stage_wants(["stiffness", "tuning"]), given={"geometry": cavity})
    d = art["detuning"]
    assert row["outputs"]["axial_stiffness_kn_per_mm"] == pytest.approx(
        d.axial_stiffness_n_per_m * 1e-6, rel=1e-9)
    assert row["outputs"]["tuning_sensitivity_khz_per_mm"] == pytest.approx(
        d.tuning_sensitivity_hz_per_m * 1e-6, rel=1e-9)
