"""The ROM's Lorentz and helium-pressure inputs (schema cavityrom.rom/3, issue 21).

Oracles:
- a static solve of the full FE model (the detuning stage's method, on each ROM support): the
  ROM's modal sum of K_L,i = c_det,i b_L,i / k_i plus its residual equals it (and the same for
  df/dp), and the state space's DC gain equals it;
- a sign law: the Lorentz load and Slater's vector are the same wall integral with opposite
  signs (g = −(f/U) f_L), so every K_L,i = −(f/U)(φᵢᵀf_L)²/k_i ≤ 0, and the partial sums fall
  monotonically toward the static value as modes are added;
- two static methods on the free-free body (inertia relief with one dof held, against the
  ROM's bordered system) and the fixed-free case against the detuning stage's "one-free" K_L;
- exact file round trips (rom.json, rom.mat) and a cavityrom.rom/2 file still loading.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SMALL_RUN_OVERRIDES as SMALL  # noqa: E402

from cavityrom import load_config
from cavityrom.errors import InputError
from cavityrom.supports import ACTUATED_SUPPORTS

#: the modal sum plus residual against the static solve (two sparse direct solves of the same
#: K: their agreement is limited by the factorisations' round-off, 1e-12 measured)
STATIC_RTOL = 1e-6


@pytest.fixture(scope="module", params=[False, True], ids=["ideal-supports", "end-spring"])
def cavity(request):
    import cavityrom as cr
    from cavityrom.detuning import analyse_detuning

    sets = SMALL + (["supports.end_spring=true"] if request.param else [])
    cfg = load_config(overrides=sets)
    cav = cr.geometry.build(cfg)
    rf = cr.rf.analyse(cav, cfg)
    modal = cr.fem.operators(cav, cfg)
    k_end = cfg.supports.end_spring_n_per_m if request.param else None
    return cfg, modal, analyse_detuning(modal, rf, k_end=k_end)


def _rom(cfg, modal, det, bc, modes=None, **kw):
    from cavityrom.rom import reduce

    return reduce(modal, cfg, bc=bc, detuning=det, keep="all",
                  **({"modes": modes} if modes else {"fmax_hz": 20e3}), **kw)


@pytest.mark.parametrize("bc", ACTUATED_SUPPORTS)
def test_modal_sums_plus_residuals_equal_the_static_solves(cavity, bc):
    """K_L and df/dp of the support: Σ modes + residual = static solve (1e-6); DC gain too."""
    import control

    cfg, modal, det = cavity
    rom = _rom(cfg, modal, det, bc, modes=4)
    static = det.by_support[bc]
    kl = rom.lorentz_coefficients_hz_per_mv_m2
    assert np.all(kl <= 1e-12 * abs(kl).max())
    total_kl = kl.sum() + rom.detuning_feedthrough_lorentz_hz_per_mv_m2
    assert total_kl == pytest.approx(static["lorentz_coefficient_hz_per_mv_m2"], rel=STATIC_RTOL)
    dfdp = (rom.c_detuning_hz_per_unit * rom.b_pressure / rom.modal_stiffness_n_per_m).sum() \
        + rom.detuning_feedthrough_pressure_hz_per_mbar
    assert dfdp == pytest.approx(static["pressure_sensitivity_hz_per_mbar"], rel=STATIC_RTOL)
    ss = rom.to_statespace()
    assert ss.input_labels == ["u", "eacc2", "p_he"] and ss.output_labels == ["y", "df"]
    dc = control.dcgain(ss)
    assert dc[1, 1] == pytest.approx(static["lorentz_coefficient_hz_per_mv_m2"], rel=STATIC_RTOL)
    assert dc[1, 2] == pytest.approx(static["pressure_sensitivity_hz_per_mbar"], rel=STATIC_RTOL)
    assert dc[1, 0] == pytest.approx(
        float(rom.c_detuning_hz_per_unit @ (rom.b / rom.modal_stiffness_n_per_m))
        + rom.detuning_feedthrough_hz_per_n, rel=1e-9)


def test_static_lorentz_coefficients_of_two_methods(cavity):
    """Fixed-free is the detuning stage's "one-free" case (right end clamped) when no spring
    holds the right end; free-free by inertia relief equals the ROM's bordered static solve."""
    from cavityrom.fem.supports import balanced_load
    from cavityrom.rom.boundary import static_response

    cfg, modal, det = cavity
    kl = det.lorentz_coefficient_hz_per_mv_m2
    if "end-spring" not in kl:
        assert det.by_support["fixed-free"]["lorentz_coefficient_hz_per_mv_m2"] == pytest.approx(
            kl["one-free"], rel=1e-9)
    system = modal.support_system(0, "free-free")
    x = static_response(system, "free-free", balanced_load(system, det.lorentz_load))
    assert float(det.g @ x) == pytest.approx(
        det.by_support["free-free"]["lorentz_coefficient_hz_per_mv_m2"], rel=STATIC_RTOL)


def test_partial_sums_fall_monotonically_to_the_static_value(cavity):
    """Every term has the sign of the static K_L, so |static − Σ_{i≤n}| never grows with n, and
    the modes up to 20 kHz leave less of it to the residual than the first mode alone."""
    cfg, modal, det = cavity
    rom = _rom(cfg, modal, det, "mid-fixed")
    static = det.by_support["mid-fixed"]["lorentz_coefficient_hz_per_mv_m2"]
    assert static < 0
    gaps = np.abs(static - np.cumsum(rom.lorentz_coefficients_hz_per_mv_m2))
    assert np.all(np.diff(gaps) <= 1e-12 * abs(static))
    assert gaps[-1] < gaps[0]
    assert abs(rom.detuning_feedthrough_lorentz_hz_per_mv_m2) == pytest.approx(gaps[-1],
                                                                               rel=STATIC_RTOL)


def test_rom3_files_round_trip_and_rom2_still_loads(cavity, tmp_path):
    """rom.json reloads bit for bit with its loads; rom.mat carries the same A, B, C, D; a file
    without the loads (cavityrom.rom/2) still loads with one input; half a pair is refused."""
    import json

    import scipy.io

    from cavityrom.rom.model import ModalROM

    cfg, modal, det = cavity
    rom = _rom(cfg, modal, det, "fixed-free", modes=3)
    path = rom.save(tmp_path / "rom.json")
    back = ModalROM.load(path)
    for name in ("b_lorentz", "b_pressure"):
        assert np.array_equal(getattr(back, name), getattr(rom, name))
    assert back.detuning_feedthrough_lorentz_hz_per_mv_m2 == rom.detuning_feedthrough_lorentz_hz_per_mv_m2
    rom.save_mat(tmp_path / "rom.mat")
    mat = scipy.io.loadmat(tmp_path / "rom.mat")
    A, B, C, D, _, _ = rom.io_matrices()
    for name, ref in (("A", A), ("B", B), ("C", C), ("Dss", D)):
        assert np.array_equal(mat[name], ref), name
    assert B.shape == (2 * rom.n_modes, 3) and C.shape == (2, 2 * rom.n_modes)
    data = json.loads(path.read_text())
    old = {k: v for k, v in data.items() if not k.startswith(("b_lorentz", "b_pressure"))
           and "lorentz" not in k and "pressure" not in k}
    old["schema"] = "cavityrom.rom/2"
    two = ModalROM.from_dict(old)
    assert not two.has_loads and two.to_statespace().ninputs == 1
    data["b_pressure"] = None
    with pytest.raises(InputError, match="together"):
        ModalROM.from_dict(data)
