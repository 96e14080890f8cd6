"""The detuning stage's Markdown summary (and report section), from a DetuningResult."""

from __future__ import annotations

from .analysis import DetuningResult

__all__ = ["summary_markdown", "PUBLISHED"]

#: published figures the summary compares with (value, unit, source and conditions)
PUBLISHED = {
    "tuning": (300.0, "kHz/mm", "TESLA design reports (about 300 kHz/mm; the DESY page's 35 kHz/mm "
               "is a likely typo)", "cavity in its tuner and helium vessel"),
    "stiffness": ((1.0, 3.0), "kN/mm", "order quoted for TESLA-type nine-cell cavities (issue 13)",
                  "with end groups"),
    "kl_stiff": (-1.0, "Hz/(MV/m)^2", "DESY XFEL cavity page; ACE3P TEM3P tutorial 3",
                 "stiffened cavity (rings) held by a stiff tuner in its helium vessel"),
    "kl_free": (-5.9, "Hz/(MV/m)^2", "ACE3P TEM3P tutorial 3 (one TESLA cell, 3 mm Nb, E = 118 GPa, "
                "nu = 0.38, one iris fixed, the other free; deformed-mesh re-solve)",
                "one unstiffened cell, one end free"),
}


def _pct(a: float, b: float) -> str:
    return f"{100 * (a / b - 1):+.0f} %"


def summary_markdown(r: DetuningResult, heading: bool = True) -> str:
    """Static figures, published values side by side, the Slater check, per-mode detuning."""
    kl = r.lorentz_coefficient_hz_per_mv_m2
    k_knmm = r.axial_stiffness_n_per_m * 1e-6
    dfdl = r.tuning_sensitivity_hz_per_m * 1e-6
    lines = (["# cavityrom detuning", ""] if heading else []) + [
        f"Pi mode {r.pi_mode_frequency_hz / 1e6:.6f} MHz; half-bandwidth f/(2 Q_L) = "
        f"{r.half_bandwidth_hz:.1f} Hz with the **assumed** loaded Q_L = {r.loaded_q:g} (`rf.loaded_q`). "
        "All numbers are for the **bare, unstiffened niobium shell** of the geometry stage (no "
        "stiffening rings unless enabled, no helium vessel, no end groups), n = 0 static solves with "
        "the fem stage's operators and Slater's theorem with the rf stage's pi mode.", "",
        "| quantity | computed | conditions |", "|---|---|---|",
        f"| axial stiffness | {k_knmm:.3f} kN/mm | equal and opposite end forces, right end clamped |",
        f"| tuning sensitivity df/dL | {dfdl:.1f} kHz/mm | the same stretch; > 0: stretching raises f |",
        f"| K_L, both end faces clamped | {kl['both-clamped']:.3f} Hz/(MV/m)^2 | radiation pressure at Eacc, ideal clamps |",
        f"| K_L, left end free (right clamped) | {kl['one-free']:.3f} Hz/(MV/m)^2 | |",
        f"| K_L, right end free (left clamped) | {kl['one-free-right']:.3f} Hz/(MV/m)^2 | "
        f"differs by {100 * abs(kl['one-free-right'] / kl['one-free'] - 1):.2f} % (end cells differ slightly) |",
        f"| K_L, spring face released axially (k_end -> 0) | {kl['flange-released']:.3f} Hz/(MV/m)^2 | "
        "left face U_r, U_theta clamped |",
    ]
    if "end-spring" in kl:
        lines.append(f"| K_L at supports.end_spring_n_per_m = {r.end_spring_n_per_m:g} N/m | "
                     f"{kl['end-spring']:.3f} Hz/(MV/m)^2 | spring at the left end, right end clamped |")
    lines += [f"| helium pressure df/dp | {r.pressure_sensitivity_hz_per_mbar:.3f} Hz/mbar | 1 mbar on the "
              "outer wall (not the end faces), vacuum inside, both ends clamped; per mbar of pressure rise |", ""]
    pub = PUBLISHED
    lo, hi = pub["stiffness"][0]
    lines += ["Against published values (the published cavities are *not* bare shells: differences "
              "in the conditions are listed):", "",
              "| quantity | computed | published | difference | published conditions, source |",
              "|---|---|---|---|---|",
              f"| df/dL (kHz/mm) | {dfdl:.1f} | {pub['tuning'][0]:g} | {_pct(dfdl, pub['tuning'][0])} | "
              f"{pub['tuning'][3]}; {pub['tuning'][2]} |",
              f"| stiffness (kN/mm) | {k_knmm:.2f} | {lo:g}-{hi:g} | "
              f"{'inside' if lo <= k_knmm <= hi else 'outside'} the range | {pub['stiffness'][3]}; {pub['stiffness'][2]} |",
              f"| K_L stiff support (Hz/(MV/m)^2) | {kl['both-clamped']:.2f} (ideal clamps) | "
              f"{pub['kl_stiff'][0]:g} | {_pct(kl['both-clamped'], pub['kl_stiff'][0])} | "
              f"{pub['kl_stiff'][3]}; {pub['kl_stiff'][2]} |",
              f"| K_L one end free (Hz/(MV/m)^2) | {kl['one-free']:.2f} | {pub['kl_free'][0]:g} | "
              f"{_pct(kl['one-free'], pub['kl_free'][0])} | {pub['kl_free'][3]}; {pub['kl_free'][2]} |", "",
              "Why they differ: ideal clamps are stiffer than any tuner (the K_L(k_end) curve shows where "
              "a real tuner of 10-50 kN/mm sits); the measured -1 Hz/(MV/m)^2 includes the stiffening "
              "rings this bare shell lacks and the tuner's finite stiffness; the ACE3P cell is one cell "
              "with a stiffer material (E = 118 GPa vs "
              "the configured niobium) and a 3 mm wall.", ""]
    curve = r.lorentz_vs_end_stiffness
    lines += ["K_L against the stiffness k_end of an axial spring between the left end face and ground "
              "(right end clamped):", "", "| k_end (N/m) | K_L (Hz/(MV/m)^2) |", "|---|---|"]
    lines += [f"| {row['k_end_n_per_m']:.3g} | {row['lorentz_coefficient_hz_per_mv_m2']:.3f} |"
              for row in curve[::5] + ([curve[-1]] if (len(curve) - 1) % 5 else [])]
    lines.append("")
    chk = r.slater_check
    if chk:
        lines += ["Slater against the direct re-solve of the pi mode on the vacuum mesh moved by the "
                  "FE wall displacement (extended into the vacuum by a Laplace solve):", "",
                  "| case | peak wall displacement (m) | Slater (Hz per m of peak) | central difference | "
                  "re-solve / Slater - 1 | (f(a) - f0)/(a Slater) | min element area ratio |",
                  "|---|---|---|---|---|---|---|"]
        for name, case in chk["cases"].items():
            for row in case["amplitudes"]:
                cd = "-" if row["central_hz_per_m"] is None else f"{row['central_hz_per_m']:.6g}"
                lines.append(f"| {name} | {row['amplitude_m']:.0e} | {case['slater_hz_per_m']:.6g} | "
                             f"{cd} | {100 * row['relative_difference']:+.4f} % ({row['difference_of']}) | "
                             f"{row['one_sided_over_slater']:.5f} | {row.get('min_element_area_ratio', float('nan')):.3f} |")
        lines += ["", "The one-sided ratio stays at 1 while the wall moves linearly; it departs where "
                  "the second-order term grows (`cavityrom detuning` sweeps 1e-6 ... 1e-3 m). Where the "
                  "move approaches the size of the wall elements (`rf.wall_mesh_size_mm`), the moved "
                  "mesh degrades (area ratio far below 1, or <= 0: inverted elements) and the re-solve "
                  "itself is no longer a valid reference."]
        lines.append("")
    lines += ["Detuning per n = 0 mode (fem stage's mass-normalised shapes; Hz per um of mean axial "
              "motion of the left end face):", "",
              "| support | # | f (Hz) | family | Hz per unit (m kg^1/2) | Hz/um of left end |",
              "|---|---|---|---|---|---|"]
    for m in r.mode_detuning:
        if m["family"] == "torsional":
            continue
        per = "-" if m["detuning_hz_per_um"] is None else f"{m['detuning_hz_per_um']:.1f}"
        lines.append(f"| {m['bc']} | {m['index']} | {m['frequency_hz']:.2f} | {m['family']} | "
                     f"{m['detuning_hz_per_unit']:.4g} | {per} |")
    tors = [m for m in r.mode_detuning if m["family"] == "torsional"]
    if tors:
        worst = max(abs(m["detuning_hz_per_unit"]) for m in tors)
        lines += ["", f"Torsional n = 0 modes (U_theta only, no normal wall motion) detune by at most "
                  f"{worst:.1e} Hz per unit (round-off)."]
    if r.higher_harmonics:
        lines += ["", "Modes with n >= 1 do not detune the pi mode to first order: their displacement "
                  "varies as cos(n theta), and int_0^2pi cos(n theta) d theta = 0. By quadrature over "
                  "theta (64 points):", "", "| support | n | f (Hz) | Slater integral (Hz per unit) | "
                  "same with abs(cos n theta) |", "|---|---|---|---|---|"]
        lines += [f"| {h['bc']} | {h['harmonic']} | {h['frequency_hz']:.2f} | {h['detuning_hz_per_unit']:.2e} | "
                  f"{h['without_cancellation_hz_per_unit']:.3g} |" for h in r.higher_harmonics]
    lines += ["", f"Wall quadrature: {r.mesh['wall_points']} points on the mechanical inner wall, RF "
              f"fields by exact point evaluation (largest move into the vacuum mesh "
              f"{r.nudge_m:.0e} m). Timings (s): "
              + ", ".join(f"{k} {v:.2f}" for k, v in r.timings_s.items()), ""]
    if heading:
        lines += ["Files: detuning.json, slater.npz, wall_pressure.png, lorentz_vs_end_stiffness.png, "
                  "mode_detuning.png" + (", slater_check.png" if chk else ""), ""]
    return "\n".join(lines)
