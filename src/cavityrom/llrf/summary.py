"""The llrf stage's Markdown: the error table against the tolerances, the assumptions, the
operating point, the Lorentz coefficients per mode, bistability and ponderomotive stability."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .study import LLRFResult

__all__ = ["summary_markdown"]


def _f(x, fmt: str = ".3g") -> str:
    return "n/a" if x is None else format(x, fmt)


def summary_markdown(r: "LLRFResult", heading: bool = True) -> str:
    """The report section (and ``summary.md``) of an :class:`LLRFResult`."""
    op, lz, tol = r.operating_point, r.lorentz, r.tolerances
    lines = ["# LLRF: the cavity field with the loops closed", ""] if heading else []
    main = r.cases[r.operating_case]
    lines += [
        f"**{r.operation.upper()} operation, every loop closed** ({main['description']}): "
        f"{main['amplitude_error_rms_percent']:.3g} % rms amplitude, {main['phase_error_rms_deg']:.3g} "
        f"deg rms phase: {main['verdict']}.", "",
        f"Tolerances: {tol['amplitude_rms_percent']:g} % rms amplitude, {tol['phase_rms_deg']:g} "
        f"deg rms phase ({tol['source']}).", "",
        "| case | amplitude rms (%) | amplitude peak (%) | phase rms (deg) | phase peak (deg) | "
        "detuning rms (Hz) | detuning peak (Hz) | peak P_fwd (kW) | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, c in r.cases.items():
        lines.append(f"| {c['description']} | {c['amplitude_error_rms_percent']:.3g} | "
                     f"{c['amplitude_error_peak_percent']:.3g} | {c['phase_error_rms_deg']:.3g} | "
                     f"{c['phase_error_peak_deg']:.3g} | {c['detuning_rms_hz']:.3g} | "
                     f"{c['detuning_peak_hz']:.3g} | {c['forward_power_peak_kw']:.4g} | "
                     f"{c['verdict']} |")
    lines += ["", "**Assumptions**", ""]
    lines += [f"- {k.replace('_', ' ')}: {v}" for k, v in r.assumptions.items() if v]
    loop = r.loop
    lines += ["", f"**RF feedback**: K_p = {loop['kp']:.4g}, K_i = {loop['ki_per_s']:.4g} 1/s "
                  f"({loop['gains']}); gain margin {loop['gain_margin_db']:.3g} dB, phase margin "
                  f"{loop['phase_margin_deg']:.3g} deg, crossover {loop['crossover_hz'] * 1e-3:.3g} kHz, "
                  f"peak sensitivity {loop['peak_sensitivity']:.3g}.", ""]
    lines += [f"**Operating point**: V = {op['voltage_mv']:.4g} MV, half-bandwidth "
              f"{op['half_bandwidth_hz']:.4g} Hz, forward power {op['forward_power_kw']:.4g} kW, "
              f"reflected {op['reflected_power_kw']:.4g} kW, beam {op['beam_power_kw']:.4g} kW; "
              f"optimal Q_L {_f(op['optimal_loaded_q'])} at detuning "
              f"{_f(op['optimal_detuning_hz'])} Hz (P_fwd {_f(op['forward_power_at_optimum_kw'], '.4g')} "
              "kW, no reflection).", ""]
    static = lz["lorentz_coefficient_static_hz_per_mv_m2"]
    lines += [f"**Lorentz-force detuning** ({lz['support']}): modal sum plus residual "
              f"K_L = {lz['lorentz_coefficient_modal_sum_hz_per_mv_m2']:.5g} Hz/(MV/m)^2, static "
              f"solve {_f(static, '.5g')} Hz/(MV/m)^2 (relative difference "
              f"{_f(lz['relative_difference'], '.1e')}); residual of the omitted modes "
              f"{lz['residual_hz_per_mv_m2']:.3g}. Every mode's K_L,i <= 0 (the Lorentz load and "
              "Slater's vector are one wall integral with opposite signs).", "",
              "| mode (Hz) | K_L,i (Hz/(MV/m)^2) | partial sum | fraction of static |",
              "|---|---|---|---|"]
    for m in lz["modes"][:12]:
        lines.append(f"| {m['frequency_hz']:.1f} | {m['lorentz_coefficient_hz_per_mv_m2']:.3g} | "
                     f"{m['cumulative_hz_per_mv_m2']:.4g} | {_f(m['cumulative_fraction_of_static'], '.4f')} |")
    if len(lz["modes"]) > 12:
        lines.append(f"| ... {len(lz['modes']) - 12} more | | | |")
    res, pm = r.resonance, r.ponderomotive
    lines += ["", f"**Bistability**: |K_L| Eacc^2 / f_half = {abs(res['kappa']):.3g} against "
                  f"8/(3 sqrt 3) = {res['threshold']:.4f}: "
                  + ("bistable (the resonance curve folds over)" if res["bistable"] else "not bistable")
                  + ".", "",
              f"**Ponderomotive stability** ({pm['drive']}): margin {pm['margin_per_s']:.4g} 1/s at "
              "the operating point (" + ("stable" if pm["stable"] else "UNSTABLE") + ")"
              + (f"; unstable over {len(pm['unstable_offsets_hz'])} of the mapped detunings"
                 if pm["unstable_offsets_hz"] else "; stable over the whole map") + ".", ""]
    pz = r.piezo
    lines += [f"**Piezo feedforward**: half-sine of {pz['amplitude_n']:.4g} N, {pz['width_ms']:.2f} ms "
              f"wide, starting {pz['pulse_start_ms_before_rf']:.2f} ms before the RF pulse; flat-top "
              f"detuning rms {pz['flattop_detuning_rms_hz_without']:.3g} Hz without it, "
              f"{pz['flattop_detuning_rms_hz_fit']:.3g} Hz with it (fit, without microphonics).", ""]
    return "\n".join(lines)
