"""`cavityrom calibrate` (FE model updating) against known answers.

Oracles, per test: synthetic targets made by the model itself at known parameter values (the fit
must recover them); the exact scaling f ∝ sqrt(E/ρ) of a homogeneous linear-elastic body (the
Jacobian columns of E and ρ, and the null direction of E and ρ varied together); independent
re-solves through the modes stage (`cavityrom.fem.solve`), which must give the same frequencies
as the calibration's cached, scaled model and the same finite-difference derivatives; the
coverage of the reported 95 % intervals under seeded 1 % noise; the files, read back by the
config loader and the `modes` command. The small cavity: one TESLA cell on a 4 mm mesh (about
0.4 s per FE solve of two supports and two harmonics).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os

import numpy as np
import pytest
from baseline import RTOL

from cavityrom.calibrate import Problem, SerialEvaluator, Target, calibrate, evaluate, parse_vary
from cavityrom.calibrate.model import clear_caches
from cavityrom.calibrate.residuals import assign, frequencies_of
from cavityrom.config import load_config

REDUCED = os.environ.get("CAVITYROM_REDUCED") == "1"
SUPPORTS = ["fixed-free", "mid-fixed"]
SMALL = ["geometry.cells=1", "mesh.size_mm=4", "modes.count=6",
         'modes.supports=["fixed-free", "mid-fixed"]']
TRUE = {"geometry.wall_thickness_mm": 3.1, "material.youngs_modulus_gpa": 112.0}


def small_config(values: dict | None = None):
    """The small cavity with config keys set (``{"material.youngs_modulus_gpa": 112.0}``)."""
    return load_config(overrides=SMALL + [f"{k}={v!r}" for k, v in (values or {}).items()])


def synthetic_targets(config, per_support: int = 6, tied: bool = False) -> list[Target]:
    """The first ``per_support`` distinct elastic modes of each support of ``config``."""
    listing, _ = evaluate(config.to_dict(), SUPPORTS)
    out = []
    for bc in SUPPORTS:
        for f, family, n, _, copy in [e for e in listing[bc] if e[4] == 0][:per_support]:
            out.append(Target(bc, f, family, n) if tied else Target(bc, f))
    return out


@pytest.fixture(scope="module")
def truth():
    true_cfg = small_config(TRUE)
    return small_config(), true_cfg, synthetic_targets(true_cfg)


def _fe_listing(config):
    """The modes stage's own listing (no scaling, no cache): geometry -> fem.solve."""
    from cavityrom.compare.listing import listing_3d
    from cavityrom.fem import solve
    from cavityrom.geometry import build

    res = solve(build(config), config)
    return {bc: [(e.frequency_hz, e.family, e.harmonic, e.index, e.copy)
                 for e in listing_3d(res.modes, bc) if not e.is_rigid] for bc in SUPPORTS}


def test_cached_scaled_model_equals_the_modes_stage(verification):
    """Oracle: fem.solve at the same config. The calibration's model solves at a canonical E
    (and ρ) and scales by sqrt(E/ρ); with end masses ρ is not scaled (they do not scale with it)
    and the operators come from `with_end_mass`. Both must equal the plain stage to the
    frequency tolerance of tests/baseline.py (1e-6): the two orders of arithmetic differ by up
    to 6.6e-10 on the lowest fixed-free bending mode (its float64 floor), a wrong scaling by
    1e-3 or more."""
    worst = 0.0
    for values in ({"material.youngs_modulus_gpa": 112.0, "material.density_kg_m3": 8300.0},
                   {"material.youngs_modulus_gpa": 95.0, "geometry.end_mass_kg": [0.4, 1.1]}):
        cfg = small_config(values)
        mine, _ = evaluate(cfg.to_dict(), SUPPORTS)
        stage = _fe_listing(cfg)
        for bc in SUPPORTS:
            assert [e[1:] for e in mine[bc]] == [e[1:] for e in stage[bc]]
            np.testing.assert_allclose([e[0] for e in mine[bc]], [e[0] for e in stage[bc]],
                                       rtol=RTOL)
            worst = max(worst, np.max(np.abs(np.array([e[0] for e in mine[bc]])
                                             / np.array([e[0] for e in stage[bc]]) - 1)))
    verification("calibration model (cached, E/rho-scaled), one cell", "the modes stage at the same config",
                 worst, f"< {RTOL:g} relative")


def test_jacobian_against_independent_fe_differences(verification):
    """Oracles: d ln f / d ln E = 1/2 exactly (the E column is analytic), checked against the
    modes stage solved at E(1 ± 1 %); and the wall-thickness column (central difference through
    the cached model, assignment frozen) against a central difference of fem.solve at
    t(1 ± 0.2 %) of the same modes, found by family and rank: within 2 % of the derivative."""
    cfg = small_config()
    targets = synthetic_targets(cfg, per_support=4)
    ps = [parse_vary("geometry.wall_thickness_mm", cfg), parse_vary("material.youngs_modulus_gpa", cfg)]
    problem = Problem(cfg, targets, ps)
    x = np.array([p.scaled(p.start) for p in ps])
    J = problem.jacobian(x)
    refs = problem.centre(x)[2]
    # E: d r / d x = (d ln f / d ln E) · span / E
    E = cfg.material.youngs_modulus_gpa
    f = {}
    for sign in (+1, -1):
        f[sign] = frequencies_of(refs, _fe_listing(
            small_config({"material.youngs_modulus_gpa": E * (1 + 0.01 * sign)})))
    dlnf_dlnE = (np.log(f[1]) - np.log(f[-1])) / (np.log(1.01) - np.log(0.99))
    np.testing.assert_allclose(dlnf_dlnE, 0.5, atol=1e-8)
    np.testing.assert_allclose(J[:, 1], 0.5 * ps[1].span / E, rtol=1e-12)
    # wall thickness: an independent central difference through the stage
    t, h = cfg.geometry.wall_thickness_mm, 0.002
    for sign in (+1, -1):
        f[sign] = frequencies_of(refs, _fe_listing(
            small_config({"geometry.wall_thickness_mm": t * (1 + h * sign)})))
    dlnf_dt = (np.log(f[1]) - np.log(f[-1])) / (2 * h * t)
    assert np.max(np.abs(J[:, 0])) > 0.05             # the wall moves the frequencies
    np.testing.assert_allclose(J[:, 0] / ps[0].span, dlnf_dt, rtol=0.02)
    verification("calibration Jacobian: d ln f / d ln E by the modes stage at E(1 ± 1 %)", "exactly 1/2",
                 np.max(np.abs(dlnf_dlnE - 0.5)), "< 1e-8 absolute")
    verification("calibration Jacobian: wall-thickness column", "central differences of the modes stage",
                 np.max(np.abs(J[:, 0] / ps[0].span / dlnf_dt - 1)), "< 2 % relative")


def test_synthetic_recovery_of_wall_thickness_and_modulus(truth, verification):
    """Oracle: the issue's synthetic case. Targets = the first 6 elastic modes of fixed-free and
    mid-fixed computed at t = 3.1 mm, E = 112 GPa; from the defaults (2.8 mm, 104.9 GPa), untied
    (assignment redone at every iteration), the fit recovers both within 0.5 % (asserted to
    1e-5) in at most 15 iterations; noise-free targets leave residuals and errors near zero."""
    cfg, _, targets = truth
    ps = [parse_vary(k, cfg) for k in TRUE]
    res = calibrate(cfg, targets, ps)
    for p, v in zip(ps, res.values):
        assert v == pytest.approx(TRUE[p.key], rel=1e-5), p.label
    assert res.njev <= 15 and len(res.iterations) == res.njev
    assert max(abs(r) for r in res.residuals_after) < 1e-5
    ident = res.identifiability
    assert ident.rank == 2 and all(ident.identifiable) and not ident.sentences
    for p, v, se in zip(ps, res.values, ident.standard_errors):
        assert 0 <= se < 1e-5 * v
    assert -1 < ident.correlation[0][1] < 1
    # the exact E/ρ shortcut: every evaluation at a new wall thickness is one solve, E is free
    assert res.work["solves"] <= res.work["evaluations"] <= 3 * res.nfev + 1
    verification("synthetic recovery of t = 3.1 mm, E = 112 GPa from 2.8 mm, 104.9 GPa (one cell)",
                 "the targets' own parameters", max(abs(v / TRUE[p.key] - 1) for p, v in zip(ps, res.values)),
                 "< 1e-5 relative")
    verification("synthetic recovery (one cell): Jacobian evaluations", "-", res.njev, "<= 15")


def test_reduced_method_recovers_the_synthetic_values(truth, verification):
    """Oracle: the synthetic case's own parameters, and the full method's fit. ``--method
    reduced`` fits on the moved mesh (which differs from the targets' fresh mesh by the
    discretisation) and then corrects onto the full model at the fitted point (output space
    mapping, one fresh-mesh solve per correction): the corrected fit recovers t = 3.1 mm and
    E = 112 GPa to 1e-5, as the full method does, where the uncorrected first fit is off by the
    discretisation."""
    from cavityrom.calibrate.model import ReducedEvaluator
    from cavityrom.calibrate.reduced import calibrate_reduced
    from cavityrom.rb import build_reduced_model

    cfg, _, targets = truth
    ps = [parse_vary(k, cfg) for k in TRUE]
    model = build_reduced_model(cfg, ps, 1e-6)
    res = calibrate_reduced(cfg, targets, ps, model)
    errors = [abs(v / TRUE[p.key] - 1) for p, v in zip(ps, res.values)]
    assert max(errors) < 1e-5
    assert max(abs(r) for r in res.residuals_after) < 1e-5
    assert 1 <= res.work["corrections"] <= 4 and res.work["correction_max"] > 1e-7  # meshes differ
    assert res.work["meshes"] == res.work["corrections"]  # one fresh mesh per correction
    # the first (uncorrected) fit: the moved mesh's answer, off by its discretisation
    first = calibrate(cfg, targets, ps, evaluator=ReducedEvaluator(model))
    first_error = max(abs(v / TRUE[p.key] - 1) for p, v in zip(ps, first.values))
    assert first_error > 10 * max(errors)
    verification("calibrate --method reduced: synthetic recovery (one cell), corrected onto the "
                 "full model", "the targets' own parameters", max(errors), "< 1e-5 relative")
    verification("calibrate --method reduced: the uncorrected fit on the moved mesh",
                 "the targets' own parameters", first_error, "the discretisation (reported)")


def test_modulus_and_density_are_reported_unidentifiable_in_their_ratio(verification):
    """Oracle: f ∝ sqrt(E/ρ). Varying E and ρ together, the scaled Jacobian has a zero singular
    value (below 1e-12 of the other) whose direction is d ln E = d ln ρ; neither gets an error,
    the sentence names their ratio, and the identified wave speed sqrt(E/ρ) is that of the
    targets' model (E = 112 GPa, ρ = 8570 kg/m³) with a tiny error. One FE solve in all."""
    clear_caches()
    cfg = small_config()
    targets = synthetic_targets(small_config({"material.youngs_modulus_gpa": 112.0}))
    ps = [parse_vary("material.youngs_modulus_gpa", cfg), parse_vary("material.density_kg_m3", cfg)]
    ev = SerialEvaluator()
    res = calibrate(cfg, targets, ps, evaluator=ev)
    ident = res.identifiability
    s = ident.singular_values
    assert s[1] < 1e-12 * s[0] and ident.rank == 1
    v = np.array(ident.null_directions[0])
    E, rho = res.values
    expected = np.array([E / ps[0].span, rho / ps[1].span])   # d ln E = d ln ρ in scaled units
    assert abs(abs(v @ expected) / np.linalg.norm(expected) - 1) < 1e-9
    assert ident.identifiable == [False, False] and ident.standard_errors == [None, None]
    assert all(c is None for row in ident.correlation for c in row)
    assert len(ident.sentences) == 1 and "ratio" in ident.sentences[0] and "E/ρ" in ident.sentences[0]
    combo = ident.combinations[0]
    assert combo["value"] == pytest.approx(math.sqrt(112e9 / 8570.0), rel=1e-6)
    assert combo["standard_error"] < 1e-6 * combo["value"]
    assert ev.work["solves"] == 0   # the targets' solve served every evaluation (exact scaling)
    from cavityrom.calibrate.report import summary_markdown

    rows = [line for line in summary_markdown(res).splitlines()
            if line.startswith("| `material.") and "(GPa)" in line or "(kg/m^3)" in line]
    assert len(rows) == 2 and all("not identified" in r and "±" not in r for r in rows), rows
    verification("E and rho varied together: smallest / largest singular value", "f ∝ sqrt(E/rho): a null direction",
                 s[1] / s[0], "< 1e-12")
    verification("E and rho varied together: null direction vs d ln E = d ln rho", "f ∝ sqrt(E/rho)",
                 abs(abs(v @ expected) / np.linalg.norm(expected) - 1), "< 1e-9")


def test_tied_targets_and_block_tracking():
    """Oracle: hand-made listings. Tied targets take the k-th distinct mode of their family and
    harmonic (an n = 1 pair once); untied ones are assigned one-to-one among the rest; a
    perturbed listing where a torsional and a longitudinal mode of n = 0 swapped order (modes
    of uncoupled blocks cross) still reads the frequency of the same mode."""
    listing = {"fixed-free": [(100.0, "bending", 1, 1, 0), (100.0, "bending", 1, 1, 1),
                              (150.0, "longitudinal", 0, 1, 0), (160.0, "torsional", 0, 2, 0),
                              (300.0, "bending", 1, 2, 0), (300.0, "bending", 1, 2, 1)]}
    targets = [Target("fixed-free", 158.0), Target("fixed-free", 290.0, "bending", 1),
               Target("fixed-free", 99.0, "bending", 1)]
    refs = assign(targets, listing)
    assert [(r.family, r.harmonic, r.index, r.copy) for r in refs] == [
        ("torsional", 0, 2, 0), ("bending", 1, 2, 0), ("bending", 1, 1, 0)]
    swapped = {"fixed-free": [(99.0, "bending", 1, 1, 0), (99.0, "bending", 1, 1, 1),
                              (155.0, "torsional", 0, 1, 0), (158.0, "longitudinal", 0, 2, 0),
                              (301.0, "bending", 1, 2, 0), (301.0, "bending", 1, 2, 1)]}
    np.testing.assert_array_equal(frequencies_of(refs, swapped), [155.0, 301.0, 99.0])
    untied = assign([Target("fixed-free", 99.0), Target("fixed-free", 101.0)], listing)
    assert [(r.index, r.copy) for r in untied] == [(1, 0), (1, 1)]   # 3-D copies of one pair


def test_end_spring_stiffness_is_recovered_and_breaks_the_modulus_scaling():
    """Oracle: synthetic recovery with the elastic end support of the detuning issue. A plain
    tube clamped through an axial spring (fixed-free, n = 0): targets made at k = 3e7 N/m are
    recovered from 2e7 N/m; with the spring on, E no longer scales every frequency (the spring
    does not scale with E), so the E column is a difference quotient, not 1/2, checked against
    the modes stage at E ± 1 %."""
    over = ["geometry.cells=0", "mesh.size_mm=4", "modes.harmonics=[0]", "modes.count=3",
            'modes.supports=["fixed-free"]', "supports.end_spring=true"]
    cfg = load_config(overrides=over + ["supports.end_spring_n_per_m=2e7"])
    true = load_config(overrides=over + ["supports.end_spring_n_per_m=3e7"])
    listing, _ = evaluate(true.to_dict(), ["fixed-free"])
    targets = [Target("fixed-free", e[0]) for e in listing["fixed-free"][:3]]
    k = parse_vary("supports.end_spring_n_per_m=1e7:1e8", cfg)
    res = calibrate(cfg, targets, [k])
    assert res.values[0] == pytest.approx(3e7, rel=1e-5) and res.njev <= 15
    E = parse_vary("material.youngs_modulus_gpa", cfg)
    J = Problem(cfg, targets, [E]).jacobian(np.array([E.scaled(E.start)]))[:, 0] * E.start / E.span
    f = [np.array([e[0] for e in _fe_listing_of(load_config(
        overrides=over + ["supports.end_spring_n_per_m=2e7",
                          f"material.youngs_modulus_gpa={E.start * (1 + s * 0.01)!r}"]))[:3]])
         for s in (1, -1)]
    direct = (np.log(f[0]) - np.log(f[1])) / (np.log(1.01) - np.log(0.99))
    np.testing.assert_allclose(J, direct, rtol=1e-3)
    # the spring's share of the stiffness does not scale (torsional modes do not feel it: 1/2)
    assert J.min() < 0.4 and np.all(J < 0.5 + 1e-5)


def _fe_listing_of(config):
    """Elastic frequencies of the one support of ``config`` by the modes stage."""
    from cavityrom.fem import solve
    from cavityrom.geometry import build

    bc = config.modes.supports[0]
    return [(m.frequency_hz,) for m in solve(build(config), config).modes
            if m.bc == bc and m.family != "rigid"]


@pytest.mark.slow
def test_noisy_targets_intervals_cover_the_truth(truth, verification):
    """Oracle: the sampling distribution. 1 % Gaussian noise (seeded) on the synthetic targets;
    the reported 95 % intervals (± t·SE from JᵀJ and the residual variance) contain the true
    wall thickness and modulus in at least 8 of 10 trials (probability 0.99 for a correct
    interval); reduced: 3 trials, at least 2 per parameter, started from the noise-free fit."""
    cfg, true_cfg, targets = truth
    trials = range(3) if REDUCED else range(10)
    ps = [parse_vary(k, cfg) for k in TRUE]
    if REDUCED:  # start near the answer: 2-3 iterations per trial instead of 6-8
        ps = [dataclasses.replace(p, start=TRUE[p.key]) for p in ps]
    covered = np.zeros(len(ps), int)
    for seed in trials:
        rng = np.random.default_rng(seed)
        noisy = [Target(t.support, t.frequency_hz * (1 + 0.01 * rng.standard_normal()))
                 for t in targets]
        res = calibrate(cfg, noisy, ps)
        ident = res.identifiability
        assert ident.sigma == pytest.approx(0.01, rel=0.8)   # the noise level is estimated
        for i, p in enumerate(ps):
            covered[i] += abs(res.values[i] - TRUE[p.key]) <= ident.ci95[i]
    need = 2 if REDUCED else 8
    assert np.all(covered >= need), covered
    for p, c in zip(ps, covered):
        verification(f"noisy targets (1 % noise, seeded): trials whose 95 % interval covers {p.key}",
                     "the true value", c, f">= {need} of {len(trials)}")


def test_dask_evaluator_gives_the_serial_jacobian():
    """Cross-check of two executions: the Jacobian's perturbed solves on a Dask cluster (the
    sweep engine's client API, here an in-process cluster) equal the serial ones exactly."""
    from distributed import Client, LocalCluster

    from cavityrom.calibrate import DaskEvaluator

    cfg = small_config()
    targets = synthetic_targets(cfg, per_support=3)
    ps = [parse_vary("geometry.wall_thickness_mm", cfg), parse_vary("geometry.end_mass_kg[0]=0:2", cfg)]
    x = np.array([0.3, 0.4])
    clear_caches()
    serial = Problem(cfg, targets, ps).jacobian(x)
    clear_caches()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        ev = DaskEvaluator(client)
        parallel = Problem(cfg, targets, ps, evaluator=ev).jacobian(x)
        assert ev.workers == 2 and ev.work["evaluations"] == 5
    np.testing.assert_array_equal(parallel, serial)
    # a mass on the free left end lowers f (Rayleigh); mid-fixed modes of the clamped-off right
    # half do not feel it
    assert np.all(serial[:, 1] < 1e-6) and np.sum(serial[:, 1] < -1e-3) >= 3


def test_command_writes_strict_json_and_a_runnable_calibrated_toml(tmp_path):
    """Oracles: the files read back. Tied targets of the model at E = 112 GPa, E varied: the
    command recovers E, writes strict JSON (no NaN), a calibrated.toml that the config loader
    reads with the fitted E, and `cavityrom modes --config calibrated.toml` reproduces the
    fitted frequencies of calibration.json (to 1e-6, as the baseline: the calibration's scaled
    model and the stage differ by up to 6.6e-10, the float64 floor), plus the figure."""
    from cavityrom.cli import main
    from cavityrom.fem import ModalResult

    true_cfg = small_config({"material.youngs_modulus_gpa": 112.0})
    targets = synthetic_targets(true_cfg, per_support=4, tied=True)
    csv = tmp_path / "targets.csv"
    csv.write_text("support,frequency_hz,family,harmonic,weight\n" + "".join(
        f"{t.support},{t.frequency_hz!r},{t.family},{t.harmonic},1\n" for t in targets),
        encoding="utf-8")
    out = tmp_path / "cal"
    sets = sum((["--set", s] for s in SMALL), [])
    assert main(["calibrate", "--targets", str(csv), "--vary", "material.youngs_modulus_gpa",
                 "--out", str(out), "--quiet", *sets]) == 0
    text = (out / "calibration.json").read_text(encoding="utf-8")

    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    data = json.loads(text, parse_constant=refuse)
    assert data["schema"] == "cavityrom.calibration/1"
    assert data["parameters"][0]["value"] == pytest.approx(112.0, rel=1e-6)
    assert data["parameters"][0]["identifiable"] is True
    assert (out / "targets.png").stat().st_size > 10_000
    fitted = load_config(out / "calibrated.toml")
    assert fitted.material.youngs_modulus_gpa == data["parameters"][0]["value"]   # exact repr
    assert fitted.modes.supports == ("fixed-free", "mid-fixed")
    assert main(["modes", "--config", str(out / "calibrated.toml"), "--out", str(tmp_path / "m"),
                 "--quiet", "--no-figures"]) == 0
    modes = ModalResult.load(tmp_path / "m")
    by_id = {(m.bc, m.harmonic, m.index): m.frequency_hz for m in modes.modes}
    for t in data["targets"]:
        m = t["mode_after"]
        assert by_id[(t["support"], m["harmonic"], m["index"])] == pytest.approx(
            t["model_after_hz"], rel=RTOL)
