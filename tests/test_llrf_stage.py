"""The llrf stage inside `cavityrom run` and from its upstream artifacts (issue 21).

Oracles:
- the static solve of the detuning stage on the ROM's support: the plant's modal sum of K_L,i
  plus its residual equals it (1e-6), every K_L,i ≤ 0 (one wall integral with opposite signs);
- the closed forms of the steady state (forward power with beam loading, at the optimal Q_L
  and detuning P_fwd = V I₀ cos φ_b with no reflection), from rf.json's own R/Q and length;
- the linear sensitivity function of the sampled RF loop: a measured detuning line brought as a
  CSV gives the closed-loop phase error |S| times the open-loop one (1 %);
- strict JSON, the schema, and a folder that loads back to the same numbers.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from cavityrom.llrf.cavity import CavityParameters, forward_power_w


def _strict(path):
    def refuse(x):
        raise ValueError(f"bare {x} in {path}")
    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.fixture(scope="module")
def llrf_out(small_run):
    _, out, _ = small_run
    return out


def test_run_writes_the_llrf_stage(llrf_out):
    """llrf.json (strict JSON, cavityrom.llrf/1), signals.npz, every figure, the report section;
    the K_L modal sum plus residual against the static solve; the forward power formula."""
    d = _strict(llrf_out / "llrf" / "llrf.json")
    assert d["schema"] == "cavityrom.llrf/1"
    static = d["lorentz_coefficient_static_hz_per_mv_m2"]
    assert d["lorentz_coefficient_modal_sum_hz_per_mv_m2"] == pytest.approx(static, rel=1e-6)
    assert static < 0
    k = [m["lorentz_coefficient_hz_per_mv_m2"] for m in d["lorentz_modes"]]
    assert all(x <= 1e-12 * abs(static) for x in k)
    partial = [m["cumulative_hz_per_mv_m2"] for m in d["lorentz_modes"]]
    assert all(abs(static - b) <= abs(static - a) * (1 + 1e-12) for a, b in zip(partial, partial[1:]))
    rf = json.loads((llrf_out / "rf" / "rf.json").read_text())
    p = CavityParameters(rf["pi_mode_frequency_hz"], rf["r_over_q_ohm"], rf["loaded_q"],
                         rf["active_length_m"])
    op = d["operating_point"]
    v, i0 = op["gradient_mv_m"] * 1e6 * rf["active_length_m"], op["beam_current_ma"] * 1e-3
    rq, ql = rf["r_over_q_ohm"], rf["loaded_q"]
    expected = v**2 / (4 * rq * ql) * ((1 + rq * ql * i0 / v) ** 2 + (op["detuning_hz"] / p.half_bandwidth_hz) ** 2)
    assert d["forward_power_kw"] * 1e3 == pytest.approx(expected, rel=1e-12)
    assert d["forward_power_kw"] * 1e3 == pytest.approx(forward_power_w(p, v, op["detuning_hz"], i0), rel=1e-12)
    assert d["optimal_loaded_q"] == pytest.approx(v / (rq * i0), rel=1e-12)
    assert op["forward_power_at_optimum_kw"] * 1e3 == pytest.approx(v * i0, rel=1e-12)
    assert set(d["cases"]) == {"open_loop", "rf_feedback", "rf_feedback_mechanical", "pulsed",
                               "pulsed_piezo"}
    cw = d["cases"]
    # the RF loop divides the open-loop phase error by the loop gain (tens of dB at the lines)
    assert cw["rf_feedback"]["phase_error_rms_deg"] < 0.05 * cw["open_loop"]["phase_error_rms_deg"]
    assert d["piezo"]["flattop_detuning_rms_hz_fit"] < d["piezo"]["flattop_detuning_rms_hz_without"]
    assert isinstance(d["bistable"], bool) and math.isfinite(d["ponderomotive_margin"])
    with np.load(llrf_out / "llrf" / "signals.npz") as z:
        for case in d["cases"]:
            assert z[f"{case}.amplitude_mv"].size == z[f"{case}.time_s"].size
    for name in ("field_errors", "pulse", "detuning_sources", "power", "error_spectra",
                 "resonance_curve", "ponderomotive", "lorentz_modes"):
        assert (llrf_out / "llrf" / f"{name}.png").stat().st_size > 10_000, name
    report = (llrf_out / "report.md").read_text()
    assert "LLRF: the cavity field" in report and "European XFEL" in report


def _artifacts(out):
    from cavityrom.control.result import ControlResult
    from cavityrom.detuning import load_result
    from cavityrom.rf.result import RFResult
    from cavityrom.rom.stage import RomSet

    return (RFResult.load(out / "rf"), load_result(out / "detuning"),
            RomSet.load(out / "rom", "mid-fixed"), ControlResult.load(out / "control"))


def test_a_measured_detuning_line_meets_the_sensitivity_function(small_run, tmp_path):
    """A CSV of one 1 kHz, 2 Hz detuning line (no microphonic force, no helium swing): the RF
    feedback's phase error is the open-loop error times |S(f)| of the sampled loop (1 %)."""
    from cavityrom.llrf import analyse
    from cavityrom.llrf.feedback import predicted_phase_error_deg
    from cavityrom.llrf.sources import check_detuning_csv

    cfg, out, _ = small_run
    rf, det, roms, control = _artifacts(out)
    t = np.arange(0, 0.05, 5e-6)
    path = tmp_path / "line.csv"
    path.write_text("time_s,detuning_hz\n" + "".join(f"{float(a)!r},{2.0 * math.sin(2 * math.pi * 1e3 * a)!r}\n"
                                                     for a in t))
    quiet = dataclasses.replace(cfg.llrf, microphonic_lines_hz=(20.0,), microphonic_forces_n=(0.0,),
                                helium_pressure_ripple_mbar=0.0, duration_ms=50.0)
    result = analyse(rf, det, roms, None, cfg.replace(llrf=quiet), check_detuning_csv(str(path)))
    p = CavityParameters(rf.field.frequency_hz, rf.r_over_q_ohm, rf.loaded_q, rf.active_length_m)
    loop = result.loop
    amp = predicted_phase_error_deg(p, loop["kp"], loop["ki_per_s"], 1e-6, loop["delay_samples"],
                                    2.0, 1e3)
    s = result.signals["rf_feedback"]
    late = s["time_s"] > 0.01      # after the line's start-up transient
    got = np.sqrt(2) * np.sqrt(np.mean(s["phase_error_deg"][late] ** 2))
    assert got == pytest.approx(float(amp), rel=0.01)
    assert "rf_feedback_mechanical" not in result.cases      # no controller given
    assert result.assumptions["measured_detuning"].startswith("line.csv")


def test_the_folder_loads_back(llrf_out):
    """load_result gives the numbers of llrf.json and the arrays of signals.npz."""
    from cavityrom.llrf.result import load_result, to_dict

    r = load_result(llrf_out / "llrf")
    d = json.loads((llrf_out / "llrf" / "llrf.json").read_text())
    assert json.loads(json.dumps(to_dict(r), default=float))["cases"] == d["cases"]
    assert r.resonance["roots"].shape[1] == 3 and r.signals["pulsed"]["flattop"].dtype == bool


def test_cmoc_form_carries_the_static_lorentz_coefficient(llrf_out):
    """cmoc.json: f0 and Q of the plant's modes (Q = 1/(2 zeta) = 50 at rom.damping_ratio 0.01),
    and the electrical mode's mech_couplings ((rad/s)/V^2) plus the residual give back the static
    K_L of the detuning stage (1e-6)."""
    d = _strict(llrf_out / "llrf" / "cmoc.json")
    llrf = json.loads((llrf_out / "llrf" / "llrf.json").read_text())
    rom = json.loads((llrf_out / "rom" / "detuning_plant_mid-fixed.json").read_text())
    assert [m["f0"] for m in d["mechanical_modes"]] == rom["frequencies_hz"]
    assert all(m["Q"] == pytest.approx(50.0, rel=1e-12) for m in d["mechanical_modes"])
    volts_per_mv_m = d["electrical_mode"]["active_length_m"] * 1e6
    kl = sum(d["electrical_mode"]["mech_couplings"]) * volts_per_mv_m**2 / (2 * math.pi)
    assert kl + d["residual"]["lorentz_hz_per_mv_m2"] == pytest.approx(
        llrf["lorentz_coefficient_static_hz_per_mv_m2"], rel=1e-6)


def test_the_detuning_parts_add_up_and_a_held_field_holds_the_lorentz_part(llrf_out):
    """Superposition. The microphonic and helium parts of signals.npz are each input run through
    the plant alone (mode by mode, from the machine's periodic state) and the Lorentz part is
    what the simulation leaves (so the parts add up to the detuning by bookkeeping); the oracle:
    with the RF feedback holding the field, that Lorentz part must be the static K_L Eacc^2 (its
    variation below 1e-3 of it), which fails if the other parts are wrong."""
    d = json.loads((llrf_out / "llrf" / "llrf.json").read_text())
    with np.load(llrf_out / "llrf" / "signals.npz") as z:
        parts = sum(z[k] for k in z.files if k.startswith("rf_feedback.detuning_")
                    and k.endswith("_hz") and k != "rf_feedback.detuning_hz")
        total, lorentz = z["rf_feedback.detuning_hz"], z["rf_feedback.detuning_lorentz_hz"]
    assert np.allclose(parts, total, rtol=0, atol=1e-9 * np.abs(total).max())
    static = d["lorentz"]["static_detuning_at_gradient_hz"]
    assert np.abs(lorentz - static).max() < 1e-3 * abs(static)
