"""The detuning stage (issue 13): Slater's theorem on the FE wall displacement.

Oracles: the pillbox's exact Δf/f = −δ/R (Slater and the direct re-solve); the direct re-solve
on the moved vacuum mesh against Slater (default cavity in the full form); signs and the
left/right mirror symmetry; the published TESLA values (orders of magnitude, conditions stated
in the report); ∫cos nθ dθ = 0 for n >= 1; the full FE harmonic response for the ROM's detuning
row; a spring-supported rod's transcendental frequency equation for the elastic end support.
"""

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq

from cavityrom.config import default_config, load_config
from cavityrom.errors import InputError

REDUCED = bool(os.environ.get("CAVITYROM_REDUCED"))
SMALL = ["geometry.cells=1", "mesh.size_mm=2.8"]


def _artifacts(overrides):
    import cavityrom as cr
    from cavityrom.fem import operators

    cfg = load_config(overrides=overrides)
    cav = cr.geometry.build(cfg)
    return cfg, cav, cr.rf.analyse(cav, cfg), operators(cav, cfg)


@pytest.fixture(scope="module")
def default_cavity():
    """The built-in TESLA cavity: rf stage and the fem stage's n = 0 operators (no eigen solve)."""
    from cavityrom.detuning import analyse_detuning

    cfg, cav, rf, modal = _artifacts([])
    return cfg, rf, modal, analyse_detuning(modal, rf)


@pytest.fixture(scope="module")
def small():
    """One TESLA cell on the coarse mesh, with n = 0 and n = 1 modes of two supports."""
    import cavityrom as cr
    from cavityrom.detuning import analyse_detuning

    cfg = load_config(overrides=SMALL + ["modes.harmonics=[0, 1]", "modes.count=6",
                                         'modes.supports=["fixed-free", "fixed-fixed"]'])
    cav = cr.geometry.build(cfg)
    rf = cr.rf.analyse(cav, cfg)
    modal = cr.fem.solve(cav, cfg)
    return cfg, cav, rf, modal, analyse_detuning(modal, rf)


# ---------------------------------------------------------------------------- pillbox
@pytest.mark.parametrize("h_mm", [5.0, 2.5])
def test_pillbox_uniform_expansion_slater_and_resolve(h_mm, verification):
    """Oracle: a pillbox (R = 100 mm, d = 50 mm) whose side wall moves out by δ has
    Δf/f = −δ/R exactly (f ∝ 1/R). Slater on a tube mesh's inner wall (the side wall, U_r = δ)
    and the re-solve of the mesh moved by u_r = δ r/R both give it within 1e-4."""
    from cavityrom.detuning.resolve import extend_into_vacuum, resolved_frequency
    from cavityrom.detuning.wall import wall_fields_at
    from cavityrom.fem import assemble, tube_mesh
    from cavityrom.fem.surface import boundary_load, wall_quadrature
    from cavityrom.rf import ModeField, mesh_vacuum, mode_figures, pillbox_contour, solve_tm0

    R = 0.1
    mesh = mesh_vacuum(pillbox_contour(100.0, 50.0), 2 * h_mm, h_mm)
    field = ModeField.from_modes(solve_tm0(mesh, 1), 0)
    U = mode_figures(field).stored_energy_j
    tube, facets = tube_mesh(R, 0.003, 0.05, n_radial=1, n_axial=20)
    system = assemble(tube, facets, default_config().material, 0)
    quad = wall_quadrature(system, "inner")
    mh, me, _ = wall_fields_at(field, quad)
    g = -field.frequency_hz * boundary_load(quad, mh - me, system.ndof) / (4 * U)
    x = np.zeros(system.ndof)
    x[system.component_dofs["r"]] = 1.0             # U_r = 1 m: Slater per metre of δ
    slater = float(g @ x) / field.frequency_hz * R
    assert abs(slater + 1) < 1e-4
    wall = mesh.boundary_nodes("wall")
    u = np.column_stack([mesh.nodes[wall, 0] / R, np.zeros(wall.size)])
    node_u = extend_into_vacuum(field, u)
    assert np.allclose(node_u[:, 0], mesh.nodes[:, 0] / R, atol=1e-12)   # harmonic: u_r = r/R
    delta = 1e-6
    fp = resolved_frequency(field, delta * node_u, "electric")
    fm = resolved_frequency(field, -delta * node_u, "electric")
    resolve = (fp - fm) / (2 * delta) / field.frequency_hz * R
    assert abs(resolve + 1) < 1e-4
    verification(f"Slater, pillbox uniform expansion, h = {h_mm} mm", "exact df/f = -delta/R",
                 abs(slater + 1), "< 1e-4 relative")
    verification(f"direct re-solve, pillbox uniform expansion, h = {h_mm} mm", "exact df/f = -delta/R",
                 abs(resolve + 1), "< 1e-4 relative")


# ---------------------------------------------------------------------------- default cavity
def test_signs_symmetry_and_published_orders(default_cavity, verification):
    """Oracles: stretching raises an elliptical cavity's π frequency (df/dL > 0); the radiation
    pressure lowers it (K_L < 0); the left and right end cells differ only slightly, so clamping
    either end gives the same K_L within 1 %; published TESLA figures (bare shell: orders only):
    a few hundred kHz/mm (≈ 300), 1-3 kN/mm, K_L of order −1 with stiff supports and several
    times that with one end free."""
    _, rf, _, r = default_cavity
    kl = r.lorentz_coefficient_hz_per_mv_m2
    assert r.tuning_sensitivity_hz_per_m > 0
    assert kl["both-clamped"] < 0 and kl["one-free"] < 0 and kl["one-free-right"] < 0
    assert abs(kl["one-free-right"] / kl["one-free"] - 1) < 0.01
    assert 100e6 < r.tuning_sensitivity_hz_per_m < 600e6          # a few hundred kHz/mm
    assert 1e6 <= r.axial_stiffness_n_per_m <= 3e6                 # 1-3 kN/mm
    assert -3.0 < kl["both-clamped"] < -0.3                        # of order -1 Hz/(MV/m)^2
    assert kl["one-free"] / kl["both-clamped"] > 3                 # several times that
    # the pressure is outward at the equator, inward at the irises
    p = r.wall_profile["pressure_pa_at_1mv_m"]
    rr = r.wall_profile["r_m"]
    assert p[np.argmax(rr)] > 0 and p[np.argmin(np.where(rr > 0.03, rr, 1))] < 0
    # helium pressure pushes the wall inwards: the equators move in, the π frequency rises
    assert r.pressure_sensitivity_hz_per_mbar != 0
    verification("detuning: tuning sensitivity df/dL, TESLA [kHz/mm]", "published TESLA ≈ 300 kHz/mm (bare shell)",
                 r.tuning_sensitivity_hz_per_m * 1e-6, "> 0; 100 ... 600 kHz/mm")
    verification("detuning: axial stiffness, TESLA [kN/mm]", "published TESLA 1-3 kN/mm",
                 r.axial_stiffness_n_per_m * 1e-6, "1 ... 3 kN/mm")
    verification("detuning: K_L both clamped, TESLA [Hz/(MV/m)^2]", "published TESLA K_L ≈ -1 (stiffened, tuner)",
                 kl["both-clamped"], "-3 ... -0.3")
    verification("detuning: K_L one end free / both clamped", "several times the clamped K_L",
                 kl["one-free"] / kl["both-clamped"], "> 3")
    verification("detuning: K_L right end free vs left end free", "mirror symmetry of the end cells",
                 abs(kl["one-free-right"] / kl["one-free"] - 1), "< 1 % relative")


def test_lorentz_against_end_stiffness(default_cavity):
    """Oracle: limits of the spring model. K_L(k_end) moves monotonically from the axially
    released flange (k -> 0) to both ends clamped (k -> ∞): within 1 % of both-clamped at
    1e10 N/m; the rank-one update equals a direct solve with the spring in K (1e-9)."""
    from cavityrom.detuning.analysis import wall_operators
    from cavityrom.detuning.statics import StaticSolver, clamp_dofs
    from cavityrom.fem.springs import end_spring_matrix

    _, rf, modal, r = default_cavity
    kl = r.lorentz_coefficient_hz_per_mv_m2
    curve = np.array([row["lorentz_coefficient_hz_per_mv_m2"] for row in r.lorentz_vs_end_stiffness])
    assert np.all(np.diff(curve) > 0)
    assert kl["flange-released"] < curve[0] and curve[-1] < kl["both-clamped"]
    assert abs(curve[-1] / kl["both-clamped"] - 1) < 0.01
    system = modal.system(0)
    k = 1e7
    Ks = system.K + end_spring_matrix(system, "end_left", k)
    direct = StaticSolver(system.__class__(**{**system.__dict__, "K": Ks, "_dof_cache": {}}),
                          clamp_dofs(system, ("end_left", "end_right"), ("end_left",)))
    ops = wall_operators(system, rf)
    value = float(ops.g @ direct.solve(ops.lorentz))
    ks = np.array([row["k_end_n_per_m"] for row in r.lorentz_vs_end_stiffness])
    assert abs(np.interp(np.log(k), np.log(ks), curve) / value - 1) < 1e-9


@pytest.mark.slow
def test_slater_against_resolve(verification):
    """Oracle: the direct re-solve of the π mode on the vacuum mesh moved by the FE wall
    displacement. Slater agrees within 1 % for the tuner stretch and the Lorentz load; full form
    the default cavity, reduced form one cell on the coarse mesh."""
    from cavityrom.detuning import analyse_detuning

    _, _, rf, modal = _artifacts(SMALL if REDUCED else [])
    r = analyse_detuning(modal, rf, slater_check=True, check_amplitudes=(1e-5,))
    for name in ("tuner stretch", "Lorentz load"):
        row = r.slater_check["cases"][name]["amplitudes"][0]
        assert abs(row["relative_difference"]) < 0.01, (name, row)
    for name in ("tuner stretch", "Lorentz load"):
        verification(f"Slater vs re-solve, {'one cell, 2.8 mm' if REDUCED else 'TESLA'}, {name}",
                     "pi mode re-solved on the vacuum mesh moved by the FE displacement (central differences)",
                     abs(r.slater_check["cases"][name]["amplitudes"][0]["relative_difference"]), "< 1 % relative")


# ---------------------------------------------------------------------------- modes, ROM
def test_higher_harmonics_do_not_detune(small):
    """Oracle: ∫₀^{2π} cos nθ dθ = 0, so n >= 1 modes do not detune the π mode to first order
    (quadrature in θ gives zero to round-off against the size without the cancellation);
    torsional n = 0 modes have no normal wall motion."""
    r = small[-1]
    assert r.higher_harmonics
    for h in r.higher_harmonics:
        assert abs(h["detuning_hz_per_unit"]) < 1e-12 * h["without_cancellation_hz_per_unit"]
    lon = max(abs(m["detuning_hz_per_unit"]) for m in r.mode_detuning if m["family"] == "longitudinal")
    for m in r.mode_detuning:
        if m["family"] == "torsional":
            assert abs(m["detuning_hz_per_unit"]) < 1e-10 * lon


def test_mode_detuning_per_micrometre_matches_static_stretch(small):
    """Oracle: cross-check of two methods. The first fixed-free longitudinal mode is nearly the
    static stretch shape, so its Hz per µm of end motion is close (10 %) to df/dL."""
    r = small[-1]
    first = next(m for m in r.mode_detuning if m["bc"] == "fixed-free" and m["family"] == "longitudinal")
    assert abs(first["detuning_hz_per_um"] / (-r.tuning_sensitivity_hz_per_m * 1e-6) - 1) < 0.1


def test_rom_detuning_row_against_full_fe_response(small, verification):
    """Oracle: the full FE harmonic response (Slater's vector as the output row of the FE
    solve at each frequency). The 3-mode fixed-free ROM's detuning output agrees within 2 % below
    its first anti-resonance, outside ±3 % bands around resonances, with the same damping; the
    static correction is what brings it there."""
    from cavityrom.rom.build import build_rom
    from cavityrom.rom.check import check_detuning_response

    _, _, _, modal, r = small
    system = modal.system(0)
    rom = build_rom(system, bc="fixed-free", modes=3, detuning=r.g)
    check = check_detuning_response(system, rom, r.g)
    assert check["frequencies_hz"].size > 20 and check["max_error"] < 0.02
    assert check["frequencies_hz"].max() > 0.5 * rom.frequencies_hz[1]
    assert check["max_error_without_static_correction"] > check["max_error"]
    verification("ROM detuning row, one cell, 3-mode fixed-free", "full FE harmonic response with Slater's vector as output",
                 check["max_error"], "< 2 % below the first anti-resonance")


def test_rom_files_v1_and_v2():
    """Oracle: exact round trip. A cavityrom.rom/2 file with the detuning row reloads bit for bit
    and its state space has two outputs; the stored cavityrom.rom/1 file still loads (one output)."""
    from pathlib import Path

    from cavityrom.rom.model import ModalROM

    old = ModalROM.load(Path(__file__).parent / "data" / "rom_tesla_like_3modes.json")
    assert not old.has_detuning and old.to_statespace().noutputs == 1
    new = old.replace(c_detuning_hz_per_unit=[1e8, -2e8, 3e8], detuning_feedthrough_hz_per_n=-5.0)
    path = Path(os.environ.get("TMPDIR", "/tmp")) / "rom_v2_test.json"
    new.save(path)
    back = ModalROM.load(path)
    assert np.array_equal(back.c_detuning_hz_per_unit, new.c_detuning_hz_per_unit)
    ss = back.to_statespace()
    assert ss.noutputs == 2 and ss.output_labels == ["y", "df"]
    f = np.array([10.0, 300.0])
    H = np.array([ss(2j * np.pi * x)[1, 0] for x in f])
    assert np.allclose(H, back.detuning_response(f), rtol=1e-10)


def test_control_detuning_matches_rom_response(small):
    """Oracle: two methods. The control stage's open-loop detuning per measured line equals the
    ROM's own detuning response times the line amplitude (1e-9); the half-bandwidth is f/(2 Q_L)."""
    from cavityrom.control import run_control_study
    from cavityrom.control.disturbance import MEASURED_LINES_HZ
    from cavityrom.rom import reduce

    cfg, _, _, modal, r = small
    rom = reduce(modal, cfg, bc="fixed-free", detuning=r)
    study = run_control_study(rom, cfg.control)
    det = study.detuning
    ref = np.abs(rom.detuning_response(MEASURED_LINES_HZ)) * cfg.control.disturbance_force_n
    assert np.allclose([x["open_peak_hz"] for x in det["lines"]], ref, rtol=1e-9)
    assert np.isclose(det["half_bandwidth_hz"], r.pi_mode_frequency_hz / (2 * cfg.rf.loaded_q))


# ---------------------------------------------------------------------------- elastic support
def test_end_spring_rod_frequency(verification):
    """Oracle: a rod free at z = 0 with an axial spring k at z = L has tan(βL) = k/(EA β),
    f = β c/(2π), c = sqrt(E/ρ); the fixed-free tube with supports.end_spring (on its right end)
    gives its first longitudinal mode within 1 % (thin tube, Rayleigh-Love within 0.5 %)."""
    from cavityrom.fem import compute_modes, tube_mesh

    mat = default_config().material
    a, t, L = 0.039, 0.0028, 0.5
    mesh, facets = tube_mesh(a, t, L, n_radial=2, n_axial=60)
    E, rho = mat.youngs_modulus_pa, mat.density_kg_m3
    A = np.pi * ((a + t) ** 2 - a**2)
    k = 0.5 * E * A / L
    # through the modal stage's threaded solves (two supports in two threads)
    res = compute_modes(mesh, facets, mat, [0], ["fixed-free", "free-free"], 4,
                        end_spring_n_per_m=k, workers=2)
    f_fe = min(m.frequency_hz for m in res.select(bc="fixed-free", harmonic=0, family="longitudinal"))
    beta = brentq(lambda b: np.tan(b * L) - k / (E * A * b), 1e-6, np.pi / (2 * L) - 1e-9)
    f_rod = beta * np.sqrt(E / rho) / (2 * np.pi)
    assert abs(f_fe / f_rod - 1) < 0.01
    # free-free clamps no end face: the spring leaves it exactly as it is
    plain = compute_modes(mesh, facets, mat, [0], ["free-free"], 4, workers=1)
    assert [m.frequency_hz for m in res.select(bc="free-free")] == pytest.approx(
        [m.frequency_hz for m in plain.select(bc="free-free")], rel=1e-10, abs=1e-6)
    verification("end spring: first longitudinal mode of a 0.5 m tube, k = EA/(2L)",
                 "rod free at one end on a spring at the other, tan(βL) = k/(EA β)", abs(f_fe / f_rod - 1),
                 "< 1 % relative")


def test_modes_stage_reports_the_end_spring():
    """Oracle: a softer support lowers every frequency (Rayleigh quotient, K + k a aᵀ grows with
    k): the cavity's fixed-free longitudinal mode on a 1e7 N/m end spring lies below the ideal
    clamp's; the modes summary states the spring and its stiffness."""
    import cavityrom as cr
    from cavityrom.fem.stage import summary_markdown

    base = SMALL + ["modes.harmonics=[0]", 'modes.supports=["fixed-free"]', "modes.count=3"]
    cfg = load_config(overrides=base + ["supports.end_spring=true", "supports.end_spring_n_per_m=1e7"])
    cav = cr.geometry.build(cfg)
    sprung = cr.fem.solve(cav, cfg)
    clamped = cr.fem.solve(cav, load_config(overrides=base))

    def first(m):
        return min(x.frequency_hz for x in m.select(bc="fixed-free", family="longitudinal"))

    assert first(sprung) < first(clamped)
    text = summary_markdown(sprung)
    assert "Elastic end support" in text and "1e+07 N/m" in text
    assert "Elastic end support" not in summary_markdown(clamped)


# ---------------------------------------------------------------------------- bad input
def _cli(*args, cwd):
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "cavityrom.cli", *args], capture_output=True,
                          text=True, cwd=cwd, env=env)


@pytest.mark.parametrize("value", ["0", "-1e6"])
def test_bad_end_stiffness_exits_2(tmp_path, value):
    """A zero or negative k_end exits 2 naming supports.end_spring_n_per_m, nothing written."""
    with pytest.raises(InputError) as exc:
        load_config(overrides=[f"supports.end_spring_n_per_m={value}"])
    assert exc.value.parameter == "supports.end_spring_n_per_m"
    out = tmp_path / "out"
    p = _cli("detuning", "--out", str(out), "--set", f"supports.end_spring_n_per_m={value}", cwd=tmp_path)
    assert p.returncode == 2 and "supports.end_spring_n_per_m" in p.stderr
    assert not out.exists() or not any(out.iterdir())


def test_missing_rf_stage_exits_2(tmp_path):
    """Detuning without the rf stage's π mode: exit 2 naming --rf (CLI) / rf (library)."""
    from cavityrom.detuning import analyse_detuning

    p = _cli("detuning", "--out", str(tmp_path / "out"), "--rf", str(tmp_path), cwd=tmp_path)
    assert p.returncode == 2 and "--rf" in p.stderr
    with pytest.raises(InputError) as exc:
        analyse_detuning(None, None)
    assert exc.value.parameter == "rf"


def test_mid_fixed_detuning_plant_keeps_the_unseen_half(verification):
    """Oracle: the full FE harmonic response with Slater's vector as output. A mid-fixed cavity's
    right-half modes are driven by the squeeze but unseen by the left-end sensor, so the design
    ROM (keep = driven-observed) leaves them out; the detuning plant (every driven mode up to
    control.spillover_fmax_hz) matches the FE detuning within 2 % below its first anti-resonance,
    and the control stage's open-loop detuning per line equals the plant's response (1e-9)."""
    import cavityrom as cr
    from cavityrom.control import run_control_study
    from cavityrom.control.disturbance import MEASURED_LINES_HZ
    from cavityrom.rom.check import check_detuning_response

    cfg = load_config(overrides=SMALL + ["modes.harmonics=[0]", "modes.count=6",
                                         'modes.supports=["mid-fixed"]'])
    cav = cr.geometry.build(cfg)
    modal = cr.fem.solve(cav, cfg)
    det = cr.detuning.analyse(modal, cr.rf.analyse(cav, cfg), cfg, slater_check=False)
    system = modal.system(0)
    rom = cr.rom.reduce(modal, cfg, bc="mid-fixed", detuning=det)
    plant = cr.rom.detuning_plant(modal, cfg, bc="mid-fixed", detuning=det)
    assert all(m["observed"] for m in rom.mode_info)
    assert any(not m["observed"] and m["driven"] for m in plant.mode_info)
    check = check_detuning_response(system, plant, det.g)
    assert check["frequencies_hz"].size > 20 and check["max_error"] < 0.02
    study = run_control_study(rom, cfg.control, detuning_plant=plant)
    ref = np.abs(plant.detuning_response(MEASURED_LINES_HZ)) * cfg.control.disturbance_force_n
    assert np.allclose([x["open_peak_hz"] for x in study.detuning["lines"]], ref, rtol=1e-9)
    assert "detuning plant" in study.detuning["model"]
    verification("ROM detuning row, one cell, mid-fixed detuning plant",
                 "full FE harmonic response with Slater's vector as output", check["max_error"],
                 "< 2 % below the first anti-resonance")
