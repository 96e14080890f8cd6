"""``cavityrom sweep`` specs and bad input: points, sampling, validation before any work.

Fast in-process tests (no cluster). Oracles: the Cartesian product and linspace by definition,
the Latin hypercube's one-point-per-stratum property, the law of large numbers for the Monte
Carlo draws, an exact linear model for the sensitivities, and "exit 2, one line naming the key,
nothing written" for every bad spec.
"""

from __future__ import annotations

import itertools
import socket
import time

import numpy as np
import pytest
from scipy.stats import norm

from cavityrom import load_config
from cavityrom.cli import main
from cavityrom.errors import InputError
from cavityrom.sweep import SweepSpec, parse_sample, parse_vary, prepare, spec_from_toml
from cavityrom.sweep.summary import analyse

SMALL = ["geometry.cells=1", "mesh.size_mm=2.8", "modes.count=3"]


def test_grid_points_are_the_cartesian_product():
    a = parse_vary("geometry.wall_thickness_mm=2.6:3.0:3")
    b = parse_vary("material.youngs_modulus_gpa=100,110")
    c = parse_vary("geometry.cells=1:3:3")
    assert a.values == (2.6, 2.8, 3.0) and b.values == (100, 110) and c.values == (1, 2, 3)
    assert all(isinstance(v, int) for v in c.values)
    spec = SweepSpec(axes=(a, b))
    assert len(spec) == 6
    assert [tuple(p.values()) for p in spec.points()] == list(itertools.product(a.values, b.values))
    assert parse_vary('modes.supports=["free-free"],["mid-fixed"]').values == (["free-free"], ["mid-fixed"])


def test_monte_carlo_is_reproducible_and_the_latin_hypercube_is_stratified():
    dists = (parse_sample("material.youngs_modulus_gpa=normal(104.9, 2)"),
             parse_sample("geometry.wall_thickness_mm=uniform(2.7, 2.9)"))
    spec = SweepSpec(distributions=dists, samples=2000, seed=3)
    p1, p2 = spec.points(), spec.points()
    assert p1 == p2 and SweepSpec(distributions=dists, samples=2000, seed=4).points() != p1
    e = np.array([p["material.youngs_modulus_gpa"] for p in p1])
    t = np.array([p["geometry.wall_thickness_mm"] for p in p1])
    # law of large numbers: mean within 4 standard errors, sd within 10 %
    assert abs(e.mean() - 104.9) < 4 * 2 / np.sqrt(2000) and abs(e.std() / 2 - 1) < 0.1
    assert abs(t.mean() - 2.8) < 4 * (0.2 / np.sqrt(12)) / np.sqrt(2000) and t.min() >= 2.7 and t.max() <= 2.9
    n = 20
    lhs = SweepSpec(distributions=dists, samples=n, seed=1, latin_hypercube=True).points()
    u_e = norm.cdf((np.array([p["material.youngs_modulus_gpa"] for p in lhs]) - 104.9) / 2)
    u_t = (np.array([p["geometry.wall_thickness_mm"] for p in lhs]) - 2.7) / 0.2
    for u in (u_e, u_t):  # one point in each of the n equal-probability strata of every key
        assert sorted(np.floor(u * n).astype(int)) == list(range(n))


def test_spec_file_gives_the_same_points_as_the_command_line(tmp_path):
    f = tmp_path / "spec.toml"
    f.write_text('outputs = ["mass"]\n[vary]\n"geometry.wall_thickness_mm" = "2.6:3.0:3"\n'
                 '"material.youngs_modulus_gpa" = [100, 110]\n')
    from_file = SweepSpec(**spec_from_toml(f))
    cli = SweepSpec(axes=(parse_vary("geometry.wall_thickness_mm=2.6:3.0:3"),
                          parse_vary("material.youngs_modulus_gpa=100,110")), outputs=("mass",))
    assert from_file == cli
    g = tmp_path / "mc.toml"
    g.write_text('samples = 5\nseed = 2\n[sample.material]\npoisson_ratio = "normal(0.397, 0.005)"\n')
    assert SweepSpec(**spec_from_toml(g)).points() == \
        SweepSpec(distributions=(parse_sample("material.poisson_ratio=normal(0.397,0.005)"),),
                  samples=5, seed=2).points()


def test_many_points_are_checked_on_every_core_with_the_serial_result():
    """Oracle: the same spec prepared in turn (SerialExecutor). From PARALLEL_CHECKS points on,
    the checks run on forked processes: the same points in the same order with the same hashes,
    and a point whose wall self-intersects is refused naming it, as in turn."""
    from cavityrom.executor import ProcessExecutor, SerialExecutor, use
    from cavityrom.sweep.points import PARALLEL_CHECKS

    base = load_config(overrides=SMALL)
    spec = SweepSpec(distributions=(parse_sample("geometry.wall_thickness_mm=uniform(2.6,3.0)"),),
                     samples=PARALLEL_CHECKS + 6, seed=3, outputs=("lowest",))
    with use(SerialExecutor()):
        serial = prepare(spec, base, ("lowest",))
    with use(ProcessExecutor(2)):
        forked = prepare(spec, base, ("lowest",))
    assert [(p.index, p.values, p.hash) for p in forked] == [(p.index, p.values, p.hash) for p in serial]
    bad = SweepSpec(distributions=(parse_sample("geometry.wall_thickness_mm=uniform(2.6,7.0)"),),
                    samples=PARALLEL_CHECKS + 6, seed=3, outputs=("lowest",))
    messages = []
    for executor in (SerialExecutor(), ProcessExecutor(2)):
        with use(executor), pytest.raises(InputError) as err:
            prepare(bad, base, ("lowest",))
        messages.append(str(err.value))
    assert all("geometry.wall_thickness_mm" in m and "at sweep point" in m for m in messages)


def test_point_hash_covers_the_read_parts_only():
    """The hash of a point is that of its needed stages' config parts: a key no needed stage reads
    (rom.damping_ratio for the lowest frequencies) is refused as a varied key, and the same point
    under a different unread base value keeps its hash (the sample is reused)."""
    spec = SweepSpec(axes=(parse_vary("material.youngs_modulus_gpa=100,110"),))
    base = load_config(overrides=SMALL)
    h1 = [p.hash for p in prepare(spec, base, ("lowest",))]
    h2 = [p.hash for p in prepare(spec, load_config(overrides=SMALL + ["rom.damping_ratio=0.02"]),
                                  ("lowest",))]
    h3 = [p.hash for p in prepare(spec, base, ("lowest", "rom"))]
    assert h1 == h2 and len(set(h1)) == 2 and not set(h1) & set(h3)
    with pytest.raises(InputError, match="rom.damping_ratio: is not read"):
        prepare(SweepSpec(axes=(parse_vary("rom.damping_ratio=0.01,0.02"),)), base, ("lowest",))


def test_sensitivities_of_an_exact_linear_model():
    """Oracle: y = 3 x1 - 2 x2 exactly, so the +1 sd change is 3 sd(x1) and -2 sd(x2), R^2 = 1."""
    from cavityrom.sweep.points import SamplePoint

    spec = SweepSpec(distributions=(parse_sample("a.x1=normal(0,1)"), parse_sample("a.x2=uniform(0,1)")),
                     samples=50, seed=5)
    pts = [SamplePoint(i, v, None, str(i)) for i, v in enumerate(spec.points())]
    recs = {p.hash: {"outputs": {"y_hz": 3 * p.values["a.x1"] - 2 * p.values["a.x2"]}} for p in pts}
    s = analyse(spec, pts, recs)
    x1 = np.array([p.values["a.x1"] for p in pts])
    x2 = np.array([p.values["a.x2"] for p in pts])
    sens = s.sensitivities[0]
    assert sens.per_sd["a.x1"] == pytest.approx(3 * x1.std(ddof=1), rel=1e-10)
    assert sens.per_sd["a.x2"] == pytest.approx(-2 * x2.std(ddof=1), rel=1e-10)
    assert sens.r2 == pytest.approx(1.0, abs=1e-12)
    y = 3 * x1 - 2 * x2
    st = s.stats[0]
    assert (st.mean, st.p50) == pytest.approx((y.mean(), np.median(y)), rel=1e-12)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("args, names", [
    (["--vary", "geometry.wall_thickness_mm=3:1:0"], "--vary: geometry.wall_thickness_mm=3:1:0"),
    (["--vary", "geometry.wall_thicknes_mm=2,3"], "geometry.wall_thicknes_mm: unknown config key"),
    (["--vary", "geometri.cells=1,2"], "geometri.cells: unknown config section"),
    (["--sample", "material.poisson_ratio=normal(1,-1)"], "standard deviation must be > 0"),
    (["--sample", "material.poisson_ratio=normal(0.3,0.01)", "--samples", "0"], "--samples"),
    (["--sample", "material.poisson_ratio=normal(0.3,0.01)"], "--samples"),
    (["--vary", "material.poisson_ratio=0.3,0.6"],
     "material.poisson_ratio: must be a number in (-1, 0.5), got 0.6 (at sweep point 1"),
    (["--vary", "geometry.wall_thickness_mm=2.8,9"],
     "geometry.wall_thickness_mm: must be < 6.328 mm"),
    (["--vary", "mesh.size_mm=2,3", "--outputs", "lowest,stifness"], "--outputs: unknown output 'stifness'"),
    (["--vary", "mesh.size_mm=2,3", "--scheduler", "tcp://127.0.0.1:PORT"],
     "--scheduler: no Dask scheduler reachable at tcp://127.0.0.1:"),
])
def test_bad_specs_exit_2_with_one_line_and_nothing_written(tmp_path, capsys, args, names):
    out = tmp_path / "out"
    args = [a.replace("PORT", str(_free_port())) for a in args]
    t = time.perf_counter()
    sets = [x for s in SMALL for x in ("--set", s)]
    assert main(["sweep", *sets, *args, "--quiet", "--out", str(out)]) == 2
    assert time.perf_counter() - t < 20
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and names in err[0], err
    assert not out.exists()


def test_task_outputs_equal_the_scripting_api_and_reuse_the_mesh():
    """Oracle: the five-call scripting API on the same config (1e-9): the ROM output (built on the
    n = 0 operators alone) equals reduce() on a full modal solve, and the attenuation output equals
    control.design(); a second sample of the same geometry (other E) reuses the worker's mesh."""
    import cavityrom as cr
    from cavityrom.sweep import evaluate
    from cavityrom.sweep.task import clear_cache

    cfg = load_config(overrides=SMALL + ['modes.supports=["mid-fixed"]', "modes.harmonics=[0]"])
    clear_cache()
    row = evaluate(cfg.to_dict(), ["rom", "attenuation", "lowest"])
    assert row["error"] is None and row["mesh_reused"] is False
    modes = cr.fem.solve(cr.geometry.build(cfg), cfg)
    rom = cr.rom.reduce(modes, cfg)
    study = cr.control.design(rom, cfg)
    out = row["outputs"]
    got = [out[f"rom_f{i + 1}_mid-fixed_hz"] for i in range(rom.n_modes)]
    assert got == pytest.approx(list(rom.frequencies_hz), rel=1e-9)
    assert out["f_longitudinal_mid-fixed_hz"] == pytest.approx(rom.frequencies_hz[0], rel=1e-9)
    att = [out[f"attenuation_mode{i + 1}_db"] for i in range(rom.n_modes)]
    assert att == pytest.approx(list(study.attenuation_modes_db), rel=1e-9)
    assert out["attenuation_min_db"] >= cfg.control.target_attenuation_db - 1e-6
    other = load_config(overrides=SMALL + ['modes.supports=["mid-fixed"]', "modes.harmonics=[0]",
                                           "material.youngs_modulus_gpa=110"])
    row2 = evaluate(other.to_dict(), ["rom"])
    assert row2["mesh_reused"] is True
    assert row2["outputs"]["rom_f1_mid-fixed_hz"] / got[0] == pytest.approx((110 / 104.9) ** 0.5, rel=1e-8)


def test_detuning_outputs_equal_the_detuning_stage_and_run_only_what_they_need():
    """Oracle: the detuning stage called directly on the same config (1e-9 relative): the sweep's
    stiffness, df/dL, K_L (both clamped, one free, at the configured end spring) and df/dp,
    computed on the n = 0 operators alone (no eigen solve), equal ``cr.detuning.analyse`` on a
    full modal solve; a ROM sample does not solve the RF mode (the detuning row is optional)."""
    import cavityrom as cr
    from cavityrom.sweep import evaluate
    from cavityrom.sweep.outputs import stages_needed

    names = ["stiffness", "tuning", "lorentz", "pressure"]
    assert stages_needed(names) == ("geometry", "modes", "rf", "detuning")
    assert "rf" not in stages_needed(["rom", "attenuation"])
    cfg = load_config(overrides=SMALL + ['modes.supports=["fixed-free"]', "modes.harmonics=[0]",
                                         "rf.mesh_size_mm=6", "rf.wall_mesh_size_mm=2",
                                         "supports.end_spring=true", "supports.end_spring_n_per_m=2e7"])
    row = evaluate(cfg.to_dict(), names)
    assert row["error"] is None
    out = row["outputs"]
    modes = cr.fem.solve(cr.geometry.build(cfg), cfg)
    det = cr.detuning.analyse(modes, cr.rf.analyse(modes.cavity, cfg), cfg, slater_check=False)
    kl = det.lorentz_coefficient_hz_per_mv_m2
    expected = {"axial_stiffness_kn_per_mm": det.axial_stiffness_n_per_m * 1e-6,
                "tuning_sensitivity_khz_per_mm": det.tuning_sensitivity_hz_per_m * 1e-6,
                "lorentz_both_clamped_hz_per_mv_m2": kl["both-clamped"],
                "lorentz_one_free_hz_per_mv_m2": kl["one-free"],
                "lorentz_end_spring_hz_per_mv_m2": kl["end-spring"],
                "pressure_sensitivity_hz_per_mbar": det.pressure_sensitivity_hz_per_mbar}
    assert set(out) == set(expected)
    for key, value in expected.items():
        assert out[key] == pytest.approx(value, rel=1e-9), key
    # the spring sits between the clamps: K_L(both clamped) > K_L(spring) > K_L(one free)
    assert kl["both-clamped"] > kl["end-spring"] > kl["one-free"]
