"""ROM from the n = 0 FE model: boundary operators, selection, static correction, checks.

Small meshes keep this fast: a plain 1 m tube meshed in scikit-fem, and the TESLA nine-cell
cavity at a coarse 4 mm mesh (about 15 k unknowns at n = 0).
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from cavityrom.cli import main
from cavityrom.config import default_config
from cavityrom.errors import InputError
from cavityrom.fem import assemble, solve_modes, tube_mesh
from cavityrom.rom import (
    ModalROM,
    actuator_load_vector,
    build_rom,
    check_response,
    effective_mass_check,
    face_load_vector,
    harmonic_response,
    rod_table,
    sensor_row,
    static_response,
)
from cavityrom.rom.boundary import face_area_m2, rigid_modes_n0
from cavityrom.rom.build import elastic_modes_below
from cavityrom.rom.selection import rotate_degenerate

MAT = default_config().material
A_IN, T, L = 0.039, 0.0028, 1.0
REDUCED = bool(os.environ.get("CAVITYROM_REDUCED"))


@pytest.fixture(scope="module")
def tube():
    mesh, facets = tube_mesh(A_IN, T, L, n_radial=2, n_axial=200)
    return assemble(mesh, facets, MAT, harmonic=0)


@pytest.fixture(scope="module")
def tesla():
    from cavityrom.geometry import build_geometry, mesh_geometry

    cfg = default_config()
    mesh, facets = mesh_geometry(build_geometry(cfg.geometry), 4.0).to_skfem()
    system = assemble(mesh, facets, cfg.material, harmonic=0)
    sols = {bc: solve_modes(system, bc, 60) for bc in ("free-free", "fixed-free", "mid-fixed")}
    return system, sols


# ------------------------------------------------------------------ boundary operators
def test_face_load_is_one_newton_on_the_annulus(tube):
    """Oracle: exact annulus area pi (r_o^2 - r_i^2); total force f . e_z = 1 N; the sensor reads
    a uniform axial translation as itself."""
    area = face_area_m2(tube, "end_left")
    assert area == pytest.approx(np.pi * ((A_IN + T) ** 2 - A_IN**2), rel=1e-12)
    ez = tube.axial_unit_displacement()
    assert face_load_vector(tube, "end_left") @ ez == pytest.approx(1.0, rel=1e-12)
    assert sensor_row(tube) @ ez == pytest.approx(1.0, rel=1e-12)
    assert actuator_load_vector(tube, "free-free") @ ez == pytest.approx(0.0, abs=1e-12)


def test_free_free_static_squeeze_of_a_tube_is_exact(tube):
    """Oracle: uniform bar under end tractions, exact 3-D solution (uniform stress, linear U_z that
    P2 represents exactly): left end moves L / (2 E A) with the rigid modes projected out."""
    f = actuator_load_vector(tube, "free-free")
    x = static_response(tube, "free-free", f)
    ea = MAT.youngs_modulus_pa * np.pi * ((A_IN + T) ** 2 - A_IN**2)
    assert sensor_row(tube) @ x == pytest.approx(L / (2 * ea), rel=1e-8)
    assert np.abs(rigid_modes_n0(tube).T @ (tube.M @ x)).max() < 1e-12 * np.abs(x).max()


def test_sturm_count_matches_the_eigen_solve(tesla):
    """Oracle: Sylvester's law of inertia -- the number of negative pivots of K - (2 pi f)^2 M
    equals the number of eigenvalues below f, i.e. the elastic modes the eigen solver finds
    below f (60 solved per support; bounds between two modes, away from any eigenvalue)."""
    system, sols = tesla
    for bc, sol in sols.items():
        f_el = sol.frequencies_hz[~sol.rigid]
        for k in (1, 10, 40):
            bound = 0.5 * (f_el[k - 1] + f_el[k])
            assert elastic_modes_below(system, bc, bound) == k, (bc, k)


def test_fixed_fixed_is_refused(tube):
    """Oracle: docs/design.md -- a clamped end cannot be actuated, so fixed-fixed has no ROM."""
    with pytest.raises(InputError, match="clamped end"):
        build_rom(tube, bc="fixed-fixed", modes=2)
    with pytest.raises(InputError, match="clamped end"):
        actuator_load_vector(tube, "fixed-fixed")


def test_damping_ratio_per_mode_must_match_the_kept_modes(tube):
    """Oracle: the docstring's contract -- one damping ratio, or one per kept mode; three values
    for two kept modes are refused naming the parameter, two are used as given."""
    with pytest.raises(InputError, match="one per kept mode") as err:
        build_rom(tube, bc="fixed-free", modes=2, damping_ratio=[0.01, 0.02, 0.03])
    assert err.value.parameter == "rom.damping_ratio"
    rom = build_rom(tube, bc="fixed-free", modes=2, damping_ratio=[0.01, 0.02])
    assert rom.damping_ratio.tolist() == [0.01, 0.02]


# ------------------------------------------------------------------ selection and normalisation
def test_torsional_modes_are_excluded_with_reason(tube):
    """Oracle: torsion of a tube at k/(2L) sqrt(G/rho) (free-free) is uncoupled from the axial
    force; every such mode below the top ROM mode must be listed as excluded, torsional."""
    rom = build_rom(tube, bc="free-free", modes=3, keep="all")
    g = MAT.youngs_modulus_pa / (2 * (1 + MAT.poisson_ratio))
    f_tors = np.arange(1, 10) / (2 * L) * np.sqrt(g / MAT.density_kg_m3)
    f_tors = f_tors[f_tors < rom.frequencies_hz[-1]]
    excl = [e["frequency_hz"] for e in rom.source["excluded_modes"] if e["reason"].startswith("torsional")]
    np.testing.assert_allclose(excl, f_tors, rtol=1e-4)
    assert all(m["energy_share"]["z"] >= m["energy_share"]["r"] for m in rom.mode_info)
    # the symmetric (ends moving together) free-free mode is not driven by the squeeze
    assert [m["end_motion"] for m in rom.mode_info] == ["opposite (squeeze)", "same direction",
                                                        "opposite (squeeze)"]
    assert abs(rom.b[1]) < 1e-6 * abs(rom.b[0])


def test_sensor_and_mass_normalisation_agree(tube):
    """Oracle: y/u is invariant under rescaling of the modal coordinates; sensor normalisation
    gives c = [1 ... 1] (eq. 30) and m_i = 1 / c_i^2 of the mass-normalised mode."""
    a = build_rom(tube, bc="fixed-free", modes=3, normalisation="mass")
    b = build_rom(tube, bc="fixed-free", modes=3, normalisation="sensor")
    f = np.geomspace(50, 4000, 40)
    np.testing.assert_allclose(a.frequency_response(f), b.frequency_response(f), rtol=1e-10)
    assert np.all(b.c == 1.0)
    np.testing.assert_allclose(b.modal_mass_kg, 1 / a.c**2, rtol=1e-12)


def test_sensor_normalisation_refused_for_unobserved_modes(tesla):
    """Oracle: a right-half mid-fixed mode does not move the left end, so c_i = 0 cannot be scaled to 1."""
    system, sols = tesla
    with pytest.raises(InputError, match="no sensor displacement"):
        build_rom(system, sols["mid-fixed"], bc="mid-fixed", modes=3, keep="all", normalisation="sensor")


def test_degenerate_pair_rotation_puts_all_coupling_on_one_member(tube):
    """Oracle: invariants of an orthogonal rotation within a degenerate pair -- M- and K-
    orthogonality kept, |b| kept, b of the partner 0 (the squeeze member takes it all)."""
    sol = solve_modes(tube, "mid-fixed", 8)
    long = [i for i in range(sol.shapes.shape[1]) if np.isclose(sol.frequencies_hz[i], 1753.0, rtol=1e-3)]
    assert len(long) == 2  # left and right halves, split by the (non-symmetric) mesh
    X = sol.shapes[:, long]
    f = actuator_load_vector(tube, "mid-fixed")
    freqs, Y, clusters = rotate_degenerate(sol.frequencies_hz[long], X, f, rtol=1e-3)
    assert len(clusters) == 1
    np.testing.assert_allclose(Y.T @ tube.M @ Y, np.eye(2), atol=1e-10)
    b = Y.T @ f
    assert b[0] == pytest.approx(np.linalg.norm(X.T @ f), rel=1e-12)
    assert abs(b[1]) < 1e-12 * b[0]


# ------------------------------------------------------------------ static correction and checks
def test_static_correction_gives_the_full_models_static_gain(tesla):
    """Oracle: one direct static solve s K^-1 f, and the direct FE harmonic solve at 1 Hz."""
    system, sols = tesla
    rom = build_rom(system, sols["mid-fixed"], bc="mid-fixed", modes=3)
    f = actuator_load_vector(system, "mid-fixed")
    static = sensor_row(system) @ static_response(system, "mid-fixed", f)
    assert rom.frequency_response([0.0])[0].real == pytest.approx(static, rel=1e-10)
    fe = harmonic_response(system, "mid-fixed", f, sensor_row(system), [1.0])[0].real
    assert rom.replace(damping_ratio=0 * rom.damping_ratio).frequency_response([1.0])[0].real == \
        pytest.approx(fe, rel=1e-4)


@pytest.mark.parametrize("bc", ["fixed-free", "mid-fixed", "free-free"])
def test_rom_matches_full_fe_harmonic_response(tesla, bc, verification):
    """Oracle: direct sparse solve of (K - w^2 M + i w alpha M) x = f on the whole n = 0 mesh at
    200 frequencies up to the ROM's top mode; same (mass-proportional) damping in the ROM.
    Within 2 % outside +-3 % bands around resonances and anti-resonances, with the static
    correction on, for the ROM holding the longitudinal modes up to 2.6 kHz (both bands)."""
    system, sols = tesla
    rom = build_rom(system, sols[bc], bc=bc, fmax_hz=2600.0)
    check = check_response(system, rom, sols[bc], n_frequencies=200)
    assert check.frequencies_hz.size >= 200 and check.mask.sum() > 100
    assert check.frequencies_hz[-1] == pytest.approx(rom.frequencies_hz.max())
    assert check.max_error < 0.02
    assert check.max_error_no_static > 2 * check.max_error
    verification(f"ROM vs full FE harmonic response, {bc}, {rom.frequencies_hz.size} modes to 2.6 kHz (4 mm mesh)",
                 "full n = 0 FE solves at 200 frequencies, outside +-3 % bands", check.max_error,
                 "< 2 % up to the top mode")


def test_small_rom_is_accurate_only_below_its_first_antiresonances(tesla, verification):
    """Oracle: direct FE response. The 3-mode mid-fixed ROM (the control design model) meets 2 %
    from 0 Hz past its first resonance, then fails near anti-resonances (the dynamic residual of
    the omitted modes, which a constant feedthrough cannot hold) -- the reported limit."""
    system, sols = tesla
    rom = build_rom(system, sols["mid-fixed"], bc="mid-fixed", modes=3)
    check = check_response(system, rom, sols["mid-fixed"], n_frequencies=200)
    assert 1.5 * rom.frequencies_hz[0] < check.valid_up_to_hz < rom.frequencies_hz[-1]
    assert check.max_error_no_static > check.max_error
    verification("3-mode mid-fixed ROM: within 2 % of full FE up to [Hz]", "full n = 0 FE harmonic response",
                 check.valid_up_to_hz, f"between 1.5 f1 = {1.5 * rom.frequencies_hz[0]:.0f} Hz and the top mode")


def test_fixed_free_effective_masses_add_up_to_the_cavity_mass(tesla, verification):
    """Oracle: modal completeness -- for base excitation the effective axial masses of all modes
    sum to the (free part of the) body mass; 150 n = 0 modes reach it within 2 %."""
    system, _ = tesla
    res = effective_mass_check(system, "fixed-free", count=80 if REDUCED else 150)
    if not REDUCED:
        assert res["fraction_reached"] == pytest.approx(1.0, abs=0.02)
    assert res["fraction_reached"] <= 1.0 + 1e-9
    assert 3 <= res["modes_to_90_percent"] <= 10
    assert res["longitudinal_modes_to_90_percent"] >= 2
    verification(f"effective axial masses, fixed-free, {80 if REDUCED else 150} modes (fraction of the mass)",
                 "cavity mass (modal completeness)", res["fraction_reached"],
                 "<= 1 (reduced form)" if REDUCED else "within 2 % of 1")


def test_mid_fixed_pairs_of_the_two_half_cavities(tesla):
    """Oracle: the mid-plane clamp decouples the halves: each mode lives in one half; the squeeze
    drives both members (|b| alike), the left-end sensor sees only the left one (c = 0 exactly up
    to rounding); the TESLA end cells differ, so the pairs split by a little."""
    system, sols = tesla
    rom_all = build_rom(system, sols["mid-fixed"], bc="mid-fixed", modes=4, keep="all")
    pairs = rom_all.source["pairs"]
    assert len(pairs) >= 2
    for p in pairs:
        assert set(p["halves"]) == {"left", "right"}
        assert 0 < p["split_relative"] < 0.01
        b0, b1 = p["b_relative"]
        assert min(b0, b1) > 0.1 and abs(b0 - b1) < 0.1 * max(b0, b1)
        right = p["halves"].index("right")
        assert p["c_relative"][right] < 1e-6 and p["c_relative"][1 - right] > 0.1
    rom = build_rom(system, sols["mid-fixed"], bc="mid-fixed", modes=3)
    assert all(m["half"] == "left" and m["observed"] for m in rom.mode_info)
    assert all(m["pair"]["partner_half"] == "right" and not m["pair"]["partner_in_rom"]
               for m in rom.mode_info)
    assert any("not seen by the left-end sensor" in e["reason"] for e in rom.source["excluded_modes"])


def test_rod_vs_fe_table(tube, tesla):
    """Oracle: a plain tube *is* a rod at low frequency (rod within 1 % for 3 modes: Love's lateral
    inertia lowers the 3rd by 0.8 %); the nine-cell cavity is a periodic structure, so the rod
    drifts away (> 5 % by the 6th fixed-free mode)."""
    rom = build_rom(tube, bc="fixed-free", modes=3)
    rows = rod_table({"fixed-free": rom.frequencies_hz}, L, 1.0)
    assert max(abs(r["rod_over_fe"] - 1) for r in rows) < 1e-2
    system, sols = tesla
    rom = build_rom(system, sols["fixed-free"], bc="fixed-free", fmax_hz=1100.0)
    rows = rod_table({"fixed-free": rom.frequencies_hz}, 1.2757, 21.76)
    ratio = [r["rod_over_fe"] for r in rows]
    assert abs(ratio[1] - 1) < 0.02 and ratio[5] > 1.05 and ratio[-1] > 1.2


# ------------------------------------------------------------------ command
def test_command_refuses_bad_input_before_writing(tmp_path, capsys):
    """Oracle: CLI contract -- exit 2, one line naming the option, no output folder."""
    out = tmp_path / "rom"
    assert main(["rom", "--bc", "fixed-fixed", "--out", str(out), "--quiet"]) == 2
    assert "--bc" in capsys.readouterr().err and not out.exists()
    assert main(["rom", "--modes", "0", "--out", str(out), "--quiet"]) == 2
    assert not out.exists()


def test_command_writes_rom_files(tmp_path):
    """Oracle: the files load back (rom.json validated) and agree with each other (rom.mat)."""
    import scipy.io

    out = tmp_path / "rom"
    code = main(["rom", "--bc", "fixed-free", "--modes", "2", "--set", "geometry.cells=0",
                 "--set", "mesh.size_mm=2.0", "--check-frequencies", "200", "--out", str(out), "--quiet"])
    assert code == 0
    rom = ModalROM.load(out / "rom.json")
    assert rom.n_modes == 2 and rom.source["config"]["geometry"]["cells"] == 0
    A = scipy.io.loadmat(out / "rom.mat")["A"]
    assert np.array_equal(A, rom.state_matrices()[0])
    rod = ModalROM.load(out / "rom_rod.json")
    assert rod.frequencies_hz[0] == pytest.approx(rom.frequencies_hz[0], rel=1e-9)
    check = json.loads((out / "check.json").read_text())
    assert check["n_frequencies"] == 200
    for name in ("bode.png", "couplings.png", "summary.md", "rod_table.csv", "effective_mass.csv"):
        assert (out / name).stat().st_size > 0, name


def test_rom_from_modal_result_equals_rom_from_own_solve(tube):
    """Oracle: two routes to the same modes -- cavityrom.fem.compute_modes' ModalResult and the
    ROM stage's own eigen solve give the same frequencies, b, c and feedthrough."""
    from cavityrom.fem import compute_modes

    mesh, facets = tube_mesh(A_IN, T, L, n_radial=2, n_axial=200)
    result = compute_modes(mesh, facets, MAT, [0], ["fixed-free"], 24)
    a = build_rom(tube, result, bc="fixed-free", modes=3)
    b = build_rom(tube, None, bc="fixed-free", modes=3)
    np.testing.assert_allclose(a.frequencies_hz, b.frequencies_hz, rtol=1e-10)
    np.testing.assert_allclose(a.b, b.b, rtol=1e-8)
    np.testing.assert_allclose(a.c, b.c, rtol=1e-8)
    assert a.feedthrough_m_per_n == pytest.approx(b.feedthrough_m_per_n, rel=1e-8)


def test_rom_of_a_spring_supported_tube_is_the_modes_stage_model():
    """Cross-check of two paths: with ``supports.end_spring`` the ROM (``cr.rom.reduce``, which
    solves and builds its vectors on ``ModalResult.support_system``) has the modes stage's
    fixed-free longitudinal frequencies to 1e-9, below the ideally clamped tube's; its static
    compliance (with the static correction) is the rod's L/(EA) plus the spring's 1/k (measured
    0.07 %; clamped: L/(EA), 0.4 %); the table2 stage's model records the spring."""
    import cavityrom as cr
    from cavityrom.compare.stage import model_part
    from cavityrom.fem.springs import model_spring

    base = ["geometry.cells=0", "geometry.beam_pipe_length_mm=[200.0, 200.0]", "mesh.size_mm=2.8",
            "modes.harmonics=[0]", "modes.supports=['fixed-free']", "modes.count=8"]
    spring = cr.load_config(overrides=base + ["supports.end_spring=true",
                                              "supports.end_spring_n_per_m=1e8"])
    clamped = cr.load_config(overrides=base)
    roms = {}
    for name, cfg in (("spring", spring), ("clamped", clamped)):
        modes = cr.fem.solve(cr.geometry.build(cfg), cfg)
        rom = cr.rom.reduce(modes, cfg, bc="fixed-free")
        f_long = [m.frequency_hz for m in modes.select("fixed-free", 0, "longitudinal")]
        assert list(rom.frequencies_hz) == pytest.approx(f_long[:rom.n_modes], rel=1e-9)
        roms[name] = rom
        assert model_spring(model_part(modes)) == (1e8 if name == "spring" else None)
        E, L = cfg.material.youngs_modulus_gpa * 1e9, 0.4
        A = np.pi * ((0.039 + 0.0028) ** 2 - 0.039 ** 2)
        want = L / (E * A) + (1e-8 if name == "spring" else 0.0)
        assert abs(rom.frequency_response(np.array([1e-3]))[0]) == pytest.approx(want, rel=0.01)
    assert roms["spring"].frequencies_hz[0] < 0.99 * roms["clamped"].frequencies_hz[0]
