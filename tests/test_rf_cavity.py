"""RF stage on the built-in TESLA nine-cell cavity, against published and independent values.

Oracles: the published TESLA figures (Aune et al., Phys. Rev. ST Accel. Beams 3, 092001 (2000);
DESY TESLA page: 1300 MHz, k_cc 1.87 %, R/Q 1036 Ohm, G 270 Ohm, Epk/Eacc 2.0, Bpk/Eacc
4.26 mT/(MV/m)) and an independent solver run on the same contour and closure (cavsim2d 0.1.1,
NGSolve, by ``bench/bench_rf.py``: π mode 1300.176651 MHz, R/Q 1011.868 Ohm). The bare contour gives an R/Q 2.4 % below the published value (within the 3 %
of the issue); the summary states by how much and what the published convention likely is.
"""

import json
import math

import numpy as np
import pytest

from cavityrom.config import default_config, load_config
from cavityrom.geometry import build_geometry
from cavityrom.rf import C0, MU0, RFResult, analyse_rf, summary_markdown, write_figures
from cavityrom.rf.stage import save_outputs

ISSUE_KEYS = ("pi_mode_frequency_hz", "passband_hz", "cell_coupling", "field_flatness",
              "r_over_q_ohm", "geometry_factor_ohm", "epk_over_eacc", "bpk_over_eacc_mt_per_mv_m",
              "active_length_m", "end_closure")


@pytest.fixture(scope="module")
def tesla():
    cfg = default_config()
    return analyse_rf(build_geometry(cfg.geometry), cfg.rf)


def test_pi_mode_near_design_frequency(tesla, verification):
    assert abs(tesla.pi_mode_frequency_hz / 1.3e9 - 1) < 1e-3
    # the cells were designed for 1300 MHz; cavsim2d on the same contour and closure:
    # 1300.176651 MHz (bench/bench_rf.py: 7e-7 apart on the default meshes of both)
    assert abs(tesla.pi_mode_frequency_hz / 1300.176651e6 - 1) < 1e-5
    verification("RF, TESLA pi mode frequency vs cavsim2d", "cavsim2d 0.1.1, same contour and closure: 1300.176651 MHz",
                 abs(tesla.pi_mode_frequency_hz / 1300.176651e6 - 1), "< 1e-5 relative")


def test_passband_is_the_tm010_band(tesla):
    """9 modes below the pipe cut-off; mode m has m-1 sign changes of the cell peaks."""
    assert tesla.passband_hz.size == 9
    assert np.all(np.diff(tesla.passband_hz) > 0)
    assert tesla.passband_hz[-1] < tesla.pipe_cutoff_hz
    assert list(tesla.sign_changes) == list(range(9))
    assert tesla.pi_mode_index == 8
    assert tesla.pi_mode_frequency_hz == tesla.passband_hz[-1]


def test_cell_coupling(tesla, verification):
    assert abs(tesla.cell_coupling / 0.0187 - 1) < 0.05
    # the coupled-cell chain model describes the computed passband (oracle: the model itself)
    assert tesla.coupling_fit["rms_relative_residual"] < 1e-4
    verification("RF, TESLA cell coupling [%]", "DESY: 1.87 %", 100 * tesla.cell_coupling, "within 5 % of 1.87 %")


def test_figures_of_merit_against_published(tesla, verification):
    assert abs(tesla.geometry_factor_ohm / 270.0 - 1) < 0.02
    assert abs(tesla.epk_over_eacc / 2.0 - 1) < 0.03
    assert abs(tesla.bpk_over_eacc_mt_per_mv_m / 4.26 - 1) < 0.03
    assert abs(tesla.r_over_q_ohm / 1036.0 - 1) < 0.03
    verification("RF, TESLA geometry factor G [Ohm]", "DESY: G ≈ 270 Ohm", tesla.geometry_factor_ohm, "within 2 %")
    verification("RF, TESLA Epk/Eacc", "DESY: 2.0", tesla.epk_over_eacc, "within 3 %")
    verification("RF, TESLA Bpk/Eacc [mT/(MV/m)]", "DESY: 4.26", tesla.bpk_over_eacc_mt_per_mv_m, "within 3 %")
    verification("RF, TESLA R/Q vs published [Ohm]", "published 1036 Ohm", tesla.r_over_q_ohm, "within 3 %")


def test_r_over_q_against_cavsim2d_bare_contour(tesla, verification):
    """The honest number: the bare contour's R/Q is below the published one, as cavsim2d finds."""
    assert tesla.r_over_q_ohm < 1036.0
    # cavsim2d on the same contour: 1011.868 Ohm (5e-4 apart; 1.2e-4 with both meshes refined)
    assert abs(tesla.r_over_q_ohm / 1011.868 - 1) < 2e-3
    # cells only (iris to iris): the pipe fringes at v = c decelerate, so R/Q rises
    assert tesla.r_over_q_iris_to_iris_ohm > tesla.r_over_q_ohm
    text = summary_markdown(tesla)
    assert f"{tesla.r_over_q_ohm:.1f} Ohm, {100 * (tesla.r_over_q_ohm / 1036 - 1):+.2f} %" in text
    verification("RF, TESLA pi mode R/Q vs cavsim2d", "cavsim2d 0.1.1, same contour and closure: 1011.868 Ohm",
                 abs(tesla.r_over_q_ohm / 1011.868 - 1), "< 2e-3 relative")


def test_field_flatness_and_eacc(tesla):
    assert tesla.field_flatness > 0.95          # designed flat (TESLA specification: > 95 %)
    assert np.max(np.abs(tesla.cell_peaks)) == 1.0
    # Eacc = V / (N lambda / 2): the fields are scaled to 1 MV/m
    lam = C0 / tesla.pi_mode_frequency_hz
    assert math.isclose(tesla.active_length_m, 9 * lam / 2)
    assert math.isclose(tesla.voltage_v_at_1mv_m, 1e6 * tesla.active_length_m, rel_tol=1e-9)
    # DESY: active length 1.038 m
    assert abs(tesla.active_length_m - 1.038) < 1e-3
    assert math.isclose(tesla.stored_energy_j(25.0), 625 * tesla.stored_energy_j_at_1mv_m)


def test_closure_independence(tesla):
    """The pi mode moves by far less than the cavity's half bandwidth between closures."""
    f = tesla.pi_by_closure_hz
    assert set(f) == {"electric", "magnetic"}
    assert abs(tesla.closure_shift_hz) / tesla.pi_mode_frequency_hz < 1e-7
    assert abs(tesla.closure_shift_hz) < 0.1 * tesla.pi_mode_frequency_hz / (2 * tesla.loaded_q)


def test_surface_fields_sit_where_expected(tesla):
    """Epk on an iris, Bpk near an equator (oracle: the geometry of an elliptical cell)."""
    cfg = default_config().geometry
    z = tesla.iris_planes_m
    equators = 0.5 * (z[:-1] + z[1:])
    # surface E peaks near an iris (within a / 1.5 of it, the iris ellipse), B near an equator
    assert np.min(np.abs(z - tesla.epk_z_m)) < 1.5 * cfg.mid_cell.a * 1e-3
    assert np.min(np.abs(equators - tesla.bpk_z_m)) < cfg.mid_cell.A * 1e-3
    w = tesla.wall
    assert np.all(np.diff(w.s) >= 0)
    assert math.isclose(w.E.max() / 1e6, tesla.epk_over_eacc)
    assert math.isclose(MU0 * w.H.max() * 1e3, tesla.bpk_over_eacc_mt_per_mv_m)


def test_files_roundtrip_and_exact_interpolation(tesla, tmp_path):
    save_outputs(tesla, tmp_path, figures=False)
    raw = (tmp_path / "rf.json").read_text()
    data = json.loads(raw, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    assert data["schema"] == "cavityrom.rf/1"
    for key in ISSUE_KEYS:
        assert key in data
    assert (tmp_path / "fields.vtu").stat().st_size > 0
    back = RFResult.load(tmp_path)
    assert back.pi_mode_frequency_hz == tesla.pi_mode_frequency_hz
    assert np.array_equal(back.passband_hz, tesla.passband_hz)
    # the detuning stage's view: |E| and |H| on the wall from fields.npz alone (exact P2
    # interpolation at the wall's quadrature points) agree with the stage's own wall profile
    w = back.wall._replace(**{k: v[::5] for k, v in back.wall._asdict().items()})
    H, Er, Ez = back.field.evaluate(np.column_stack([w.r, w.z]))
    assert np.max(np.abs(np.abs(H) - w.H)) < 1e-8 * w.H.max()
    assert np.max(np.abs(np.hypot(Er, Ez) - w.E)) < 1e-8 * w.E.max()
    assert "R/Q" in (tmp_path / "summary.md").read_text()


def test_figures_written(tesla, tmp_path):
    paths = write_figures(tesla, tmp_path)
    assert [p.name for p in paths] == ["field_map.png", "axis_field.png", "surface_fields.png",
                                       "dispersion.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_single_cell_magnetic_closure_and_higher_modes(tmp_path):
    """One cell: no passband to fit (cell_coupling null in rf.json), flatness 1; with
    rf.modes = 3 the next TM0 modes are reported above the TM010 mode; a magnetic closure
    gives the same mode as an electric one (fields decayed in the pipes)."""
    cfg = load_config(overrides=["geometry.cells=1", "rf.modes=3", "rf.end_closure=magnetic"])
    r = analyse_rf(build_geometry(cfg.geometry), cfg.rf)
    assert r.cell_coupling is None and r.coupling_fit is None
    assert r.field_flatness == 1.0
    assert r.higher_modes_hz.size == 2 and r.higher_modes_hz[0] > r.pi_mode_frequency_hz
    assert r.end_closure == "magnetic"
    assert abs(r.closure_shift_hz) / r.pi_mode_frequency_hz < 1e-6
    save_outputs(r, tmp_path, figures=False)
    data = json.loads((tmp_path / "rf.json").read_text())
    assert data["cell_coupling"] is None
    back = RFResult.load(tmp_path)
    # the P2 dof map rebuilt from fields.npz gives the same stored energy
    assert math.isclose(back.field.volume_h2(), r.field.volume_h2(), rel_tol=1e-12)
