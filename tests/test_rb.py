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

import cavityrom.rb.model as rbm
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


def _errors(model, cfg, mesh_free=True):
    """(reduced solution, relative errors and estimates of every elastic mode vs the truth)."""
    sol = model.solve(cfg, enrich=False, mesh_free=mesh_free)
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
    floor = max(m.floor.values())
    assert 0 < floor < 0.1 * TOLERANCE      # the interpolated operators: measured, and small
    for _ in range(3):
        cfg = config_with(m.config, params, [p.lo + rng.random() * p.span for p in params])
        sol, err, est = _errors(m, cfg)
        assert sol.method == "reduced" and sol.mesh_free
        assert np.max(np.abs(err)) <= TOLERANCE
        assert np.all(est >= np.abs(err) - TRUTH_FLOOR)
        # the interpolated pencil may lie below the truth by its interpolation error only
        assert np.all(err >= -floor - TRUTH_FLOOR)
        big = np.abs(err) > 10 * TRUTH_FLOOR
        effectivities += list(est[big] / np.abs(err[big]))
        worst = max(worst, np.max(np.abs(err)))
        # the moved mesh's exact projection: Courant-Fischer, never below the truth
        moved, err_m, _ = _errors(m, cfg, mesh_free=False)
        assert not moved.mesh_free and np.max(np.abs(err_m)) <= TOLERANCE
        assert np.all(err_m >= -TRUTH_FLOOR)
        lowest = min(lowest, err_m.min())
    assert effectivities and min(effectivities) >= 1.0
    verification("reduced basis (mesh-free), one cell, 3 samples in the box: frequency error",
                 "full FE solve (shift-invert Lanczos) on the same moved mesh", worst, f"<= {TOLERANCE:g} relative")
    verification("reduced basis: smallest effectivity (estimate / error)", "the truth's error", min(effectivities),
                 ">= 1")
    verification("reduced basis on the moved mesh: smallest signed error (reduced - truth) / truth",
                 "Courant-Fischer: Ritz values >= eigenvalues", lowest, f">= -{TRUTH_FLOOR:g}")


def test_mesh_free_estimate_above_tolerance_tries_the_moved_mesh_before_a_full_solve(model, verification):
    """Oracle: the full FE solve on the same moved mesh. With the interpolation floor raised to
    twice the tolerance every mesh-free estimate exceeds it; :meth:`solve` then takes the same
    basis on the moved mesh (exact residuals, no floor), which certifies the sample: no full
    solve, no enrichment, and the frequencies within the tolerance of the truth."""
    m, params = model
    cfg = config_with(m.config, params, [p.lo + 0.37 * p.span for p in params])
    floor, solves, snapshots = dict(m.floor), m.full_solves, len(m.snapshots)
    try:
        m.floor = {key: 2 * TOLERANCE for key in m.projected}
        assert m.solve(cfg, enrich=False).error_estimate > TOLERANCE  # mesh-free: over
        sol = m.solve(cfg)
    finally:
        m.floor = floor
    assert sol.method == "reduced" and not sol.mesh_free and sol.error_estimate <= TOLERANCE
    assert m.full_solves == solves and len(m.snapshots) == snapshots
    _, err, est = _errors(m, cfg, mesh_free=False)
    assert np.max(np.abs(err)) <= TOLERANCE and np.all(est >= np.abs(err) - TRUTH_FLOOR)
    verification("reduced basis: a mesh-free estimate over the tolerance, certified on the moved "
                 "mesh instead of a full solve", "full FE solve on the same moved mesh",
                 np.max(np.abs(err)), f"<= {TOLERANCE:g} relative")


def test_refined_interpolation_lowers_the_floor_and_keeps_the_basis(monkeypatch, verification):
    """Oracles: Chebyshev interpolation of an analytic function converges (2N + 1 points give a
    far smaller measured error than N), the rebuilt terms are projected on the same bases (the
    moved-mesh Ritz values, which use no term, are unchanged to round-off), and the mesh-free
    frequencies then equal the moved mesh's (the interpolated operators the assembled ones)."""
    import cavityrom.rb.affine as rba

    cfg = load_config(overrides=OVERRIDES)
    params = [parse_vary("geometry.wall_thickness_mm=2.3:3.3", cfg)]
    with monkeypatch.context() as patch:
        patch.setattr(rba, "REFINED_MAX_POINTS", 5)  # too few points: a floor above the limit
        m = build_reduced_model(cfg, params, TOLERANCE, training=4, max_snapshots=3, seed=2)
    assert m.affine.points["wall_thickness_mm"].size == 5
    before_floor = max(m.floor.values())
    assert before_floor > rbm.FLOOR_LIMIT * TOLERANCE
    sample = config_with(m.config, params, [2.45])
    moved_before = np.array([r.frequency_hz for r in m.solve(sample, enrich=False, mesh_free=False).modal.modes])
    assert m.refine_interpolation(rounds=1)
    assert m.affine.points["wall_thickness_mm"].size == 11
    after_floor = max(m.floor.values())
    assert after_floor < 1e-3 * before_floor
    moved = m.solve(sample, enrich=False, mesh_free=False)
    assert np.allclose([r.frequency_hz for r in moved.modal.modes], moved_before, rtol=1e-9, atol=0)
    free = m.solve(sample, enrich=False)
    assert free.mesh_free
    f_free = np.array([r.frequency_hz for r in free.modal.modes])
    elastic = moved_before > 0
    assert np.max(np.abs(f_free[elastic] / moved_before[elastic] - 1)) <= after_floor + 1e-9
    verification("reduced basis: interpolation error of the operators, 11 against 5 Chebyshev points",
                 "Chebyshev convergence", after_floor / before_floor, "< 1e-3")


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


def test_group_operators_sum_to_the_assembled_operators(model, verification):
    """Oracle: :class:`FourierOperators` of the whole moved mesh. The element groups of the
    separable decomposition (rest and each pipe) partition the triangles, so their parts sum to
    the assembled K(n) and M(n) to round-off."""
    from cavityrom.fem.system import FourierOperators, group_operators
    from cavityrom.rb.affine import element_groups

    m, params = model
    cfg = config_with(m.config, params, [p.lo + 0.7 * p.span for p in params])
    cavity = m.moved_cavity(cfg)
    mesh, facets = cavity.to_skfem()
    groups = element_groups(m.morph, m.config)
    assert sum(g.size for g in groups.values()) == mesh.t.shape[1]
    assert groups["pipe0"].size and groups["pipe1"].size
    parts = group_operators(mesh, cfg.material, groups, template=m.nominal_operators)
    whole = FourierOperators(mesh, facets, cfg.material, template=m.nominal_operators)
    worst = 0.0
    for n in (0, 1):
        K, M = whole.system(n).K.toarray(), whole.system(n).M.toarray()
        Ks, Ms = np.zeros_like(K), np.zeros_like(M)
        for op in parts.values():
            Ks[np.ix_(op.dofs, op.dofs)] += op.stiffness(n).toarray()
            Ms[np.ix_(op.dofs, op.dofs)] += op.mass(n).toarray()
        worst = max(worst, np.abs(Ks - K).max() / np.abs(K).max(), np.abs(Ms - M).max() / np.abs(M).max())
    assert worst < 1e-13
    verification("element groups of the separable decomposition, summed", "FourierOperators of the whole mesh",
                 worst, "< 1e-13 relative")


def test_strain_gram_is_the_stiffness_gram():
    """Oracle: XᵀKX with the assembled K, for random vectors (no cancellation to speak of)."""
    from cavityrom.fem import assemble, tube_mesh

    mesh, facets = tube_mesh(0.039, 0.0028, 0.3, n_radial=2, n_axial=12)
    system = assemble(mesh, facets, load_config().material, harmonic=2)
    X = np.random.default_rng(1).standard_normal((system.ndof, 5))
    W = np.random.default_rng(2).standard_normal((system.ndof, 3))
    G = system.strain_operator.gram(X, 2)
    assert np.allclose(G, X.T @ (system.K @ X), rtol=1e-11, atol=1e-11 * np.abs(G).max())
    assert np.allclose(system.strain_operator.gram(X, 2, W), X.T @ (system.K @ W), rtol=1e-11,
                       atol=1e-11 * np.abs(G).max())
    assert np.allclose(np.diag(G), system.stiffness_energy(X), rtol=1e-12)


def test_lagrange_weights_reproduce_polynomials_and_whitened_rows_give_the_dual_norm():
    """Oracles: interpolation on N Chebyshev points is exact for degree < N; with Ω = I the
    whitened rows give bᵀA⁻¹b exactly (the sketch's expectation)."""
    from cavityrom.linalg import factorise
    from cavityrom.rb.affine import chebyshev_points, lagrange_weights

    x = chebyshev_points(2.6, 3.0, 6)
    for t in (2.55, 2.71, 2.8, 3.0, x[2]):
        w = lagrange_weights(x, t)
        assert w.sum() == pytest.approx(1.0, abs=1e-14)
        assert w @ (x ** 5 - 3 * x ** 2) == pytest.approx(t ** 5 - 3 * t ** 2, rel=1e-12)
    n = 200
    A = sp.random(n, n, density=0.03, random_state=4)
    A = (A + A.T + 10 * sp.eye(n)).tocsr()
    f = factorise(A)
    b = np.random.default_rng(5).standard_normal(n)
    W = f.whitened_rows(np.eye(n))
    assert float(np.sum((W @ b) ** 2)) == pytest.approx(float(b @ f.solve(b)), rel=1e-12)


def test_reduced_statics_within_their_estimates(model, verification):
    """Oracle: the detuning stage's stretch case on the same moved mesh (one factorisation, the
    RF mode of the sample's contour). The stiffness is a compliance: its estimate is the
    Galerkin error itself; df/dL carries the RF mesh's noise, measured into its floor."""
    from cavityrom.rb.statics import truth_statics

    m, params = model
    rng = np.random.default_rng(11)
    pool = [config_with(m.config, params, [p.lo + rng.random() * p.span for p in params]) for _ in range(4)]
    m.build_statics(pool)
    try:
        worst = {"stiffness": 0.0, "tuning": 0.0}
        for _ in range(2):
            cfg = config_with(m.config, params, [p.lo + rng.random() * p.span for p in params])
            red = m.solve_statics(cfg)
            _, k, t = truth_statics(m, cfg)
            err = {"stiffness": abs(red.axial_stiffness_n_per_m / k - 1),
                   "tuning": abs(red.tuning_sensitivity_hz_per_m / t - 1)}
            for key in err:
                assert err[key] <= red.estimates[key]
                worst[key] = max(worst[key], err[key])
            assert red.galerkin["stiffness"] <= TOLERANCE and err["stiffness"] <= TOLERANCE
            assert err["tuning"] < 1e-4
    finally:
        m.statics = None
    verification("reduced statics, one cell: axial stiffness", "full static solve on the same moved mesh",
                 worst["stiffness"], f"<= its estimate and {TOLERANCE:g}")
    verification("reduced statics, one cell: df/dL", "full static solve and RF mode of the sample",
                 worst["tuning"], "<= its estimate, < 1e-4 (RF mesh noise)")
