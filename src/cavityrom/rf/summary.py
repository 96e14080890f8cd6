"""``summary.md`` of the rf stage: the numbers of an :class:`~cavityrom.rf.RFResult` in Markdown.

Published TESLA values (Aune et al., Phys. Rev. ST Accel. Beams 3, 092001 (2000); DESY TESLA
cavity page) and the cavsim2d (NGSolve) figures of the same bare inner contour are quoted for
comparison; they are meaningful for the built-in TESLA geometry only.
"""

from __future__ import annotations

from .result import RFResult

__all__ = ["summary_markdown", "TESLA_PUBLISHED", "TESLA_CAVSIM2D"]

#: published TESLA nine-cell figures (DESY, https://www.desy.de/xfel-beam/cav.html; Aune et al. 2000)
TESLA_PUBLISHED = {
    "pi_mode_frequency_hz": 1.3e9,
    "cell_coupling": 0.0187,
    "r_over_q_ohm": 1036.0,
    "geometry_factor_ohm": 270.0,
    "epk_over_eacc": 2.0,
    "bpk_over_eacc_mt_per_mv_m": 4.26,
}
#: cavsim2d 0.1.1 (NGSolve) run on this very contour and closure by ``bench/bench_rf.py``
#: (``bench/cavsim2d_peer.py``: its default mesh h = 20 mm, p = 3; coupling from the same
#: dispersion fit, Epk/Eacc and Bpk/Eacc with Eacc over N·λ/2, as here)
TESLA_CAVSIM2D = {
    "pi_mode_frequency_hz": 1300.176651e6,
    "cell_coupling": 0.018793,
    "r_over_q_ohm": 1011.868,
    "geometry_factor_ohm": 271.378,
    "epk_over_eacc": 2.02042,
    "bpk_over_eacc_mt_per_mv_m": 4.24458,
}
_ROWS = (
    ("pi-mode frequency (MHz)", "pi_mode_frequency_hz", 1e-6, "{:.4f}"),
    ("cell-to-cell coupling (%)", "cell_coupling", 100.0, "{:.3f}"),
    ("R/Q (Ohm), V^2/(omega U)", "r_over_q_ohm", 1.0, "{:.1f}"),
    ("geometry factor G (Ohm)", "geometry_factor_ohm", 1.0, "{:.1f}"),
    ("Epk/Eacc", "epk_over_eacc", 1.0, "{:.3f}"),
    ("Bpk/Eacc (mT/(MV/m))", "bpk_over_eacc_mt_per_mv_m", 1.0, "{:.3f}"),
)


def _dev(value: float | None, ref: float) -> str:
    return "-" if value is None else f"{100 * (value / ref - 1):+.2f} %"


#: (caption, file name) of the rf stage's figures
FIGURE_CAPTIONS = (("|E| and |H| of the pi mode in the r-z plane", "field_map.png"),
                   ("On-axis E_z of the pi mode with the cell boundaries", "axis_field.png"),
                   ("Surface fields |E| and |H| along the wall", "surface_fields.png"),
                   ("TM010 passband and the coupled-cell dispersion fit", "dispersion.png"))


def summary_markdown(result: RFResult, heading: bool = True) -> str:
    """Markdown report of the rf stage; ``heading=False``: no title and no figure links (the run
    report shows the figures itself)."""
    r = result
    f = r.pi_mode_frequency_hz
    shift = r.closure_shift_hz
    half_bw = f / (2 * r.loaded_q)
    lines = [
        "# cavityrom rf: accelerating mode (TM0 monopole, H_phi formulation, P2)",
        "",
        f"- cells: {r.cells}; end closure of the beam pipes: {r.end_closure}; mesh "
        f"{r.mesh['size_mm']:g} mm (wall {r.mesh['wall_size_mm']:g} mm), {r.mesh['elements']} "
        f"second-order triangles, {r.mesh['dofs']} unknowns",
        f"- pi mode: **{f / 1e6:.4f} MHz** (mode {r.pi_mode_index + 1} of the passband; target "
        f"{r.target_frequency_hz / 1e6:.4f} MHz, {1e-3 * (f - r.target_frequency_hz):+.1f} kHz); "
        f"TM01 cut-off of the beam pipe {r.pipe_cutoff_hz / 1e9:.4f} GHz",
        "- TM010 passband (MHz): " + ", ".join(f"{x / 1e6:.4f}" for x in r.passband_hz),
    ]
    if len(r.higher_modes_hz):
        lines.append("- next TM0 modes (MHz): " + ", ".join(f"{x / 1e6:.4f}" for x in r.higher_modes_hz))
    if r.coupling_fit is not None:
        fit = r.coupling_fit
        lines.append(
            f"- cell-to-cell coupling k_cc = 2 (f_pi - f_0)/(f_pi + f_0) = **{100 * r.cell_coupling:.3f} %** "
            f"from the fit 1/f_m^2 = a + b cos(m pi/N) (f_0 = {fit['f0_hz'] / 1e6:.4f} MHz, "
            f"f_pi = {fit['fpi_hz'] / 1e6:.4f} MHz, k = b/a = {100 * fit['k_model']:.3f} %, rms residual "
            f"{fit['rms_relative_residual']:.1e})")
    lines += [
        f"- field flatness (min/max of the cell peaks of |E_z| on axis): **{100 * r.field_flatness:.1f} %**; "
        "cell peaks: " + ", ".join(f"{p:+.3f}" for p in r.cell_peaks),
        f"- R/Q = V^2/(omega U) = **{r.r_over_q_ohm:.1f} Ohm**; G = **{r.geometry_factor_ohm:.1f} Ohm**",
        f"- Eacc = V/(N lambda/2), N lambda/2 = {r.active_length_m:.4f} m (iris to iris "
        f"{r.geometric_active_length_m:.4f} m)",
        f"- Epk/Eacc = **{r.epk_over_eacc:.3f}** at z = {1e3 * r.epk_z_m:.1f} mm; Bpk/Eacc = "
        f"**{r.bpk_over_eacc_mt_per_mv_m:.3f} mT/(MV/m)** at z = {1e3 * r.bpk_z_m:.1f} mm",
        f"- stored energy: {r.stored_energy_j_at_1mv_m:.4f} J at 1 MV/m, "
        f"{r.stored_energy_j(25.0):.2f} J at 25 MV/m (U scales with Eacc^2)",
        f"- end closures: pi mode {r.pi_by_closure_hz['electric'] / 1e6:.6f} MHz (electric) and "
        f"{r.pi_by_closure_hz['magnetic'] / 1e6:.6f} MHz (magnetic): it moves by {shift:+.1f} Hz "
        f"({shift / f:+.1e} relative). "
        + ("That is below a tenth of the half bandwidth: the fields have decayed at the pipe "
           "ends and the pipes are long enough." if abs(shift) < 0.1 * half_bw else
           "**That is more than a tenth of the half bandwidth: the result depends on the end "
           "closure; lengthen the beam pipes.**"),
        f"- assumed loaded Q {r.loaded_q:.3g} (rf.loaded_q): half bandwidth f/(2 Q_L) = {half_bw:.1f} Hz",
        "",
        f"{'##' if heading else '###'} Against the published TESLA cavity and cavsim2d (built-in geometry only)",
        "",
        "| quantity | cavityrom | published | deviation | cavsim2d (bare contour) | deviation |",
        "|---|---|---|---|---|---|",
    ]
    for label, key, unit, fmt in _ROWS:
        v = getattr(r, key)
        vs = "-" if v is None else fmt.format(v * unit)
        pub, cs = TESLA_PUBLISHED[key], TESLA_CAVSIM2D[key]
        lines.append(f"| {label} | {vs} | {fmt.format(pub * unit)} | {_dev(v, pub)} | "
                     f"{fmt.format(cs * unit)} | {_dev(v, cs)} |")
    rq_dev = 100 * (r.r_over_q_ohm / TESLA_PUBLISHED["r_over_q_ohm"] - 1)
    rq_cs = 100 * (r.r_over_q_ohm / TESLA_CAVSIM2D["r_over_q_ohm"] - 1)
    lines += [
        "",
        f"R/Q: the bare inner contour gives {r.r_over_q_ohm:.1f} Ohm, {rq_dev:+.2f} % from the "
        f"published 1036 Ohm; an independent solver on the same bare contour (cavsim2d, NGSolve) "
        f"reports {TESLA_CAVSIM2D['r_over_q_ohm']:.1f} Ohm ({rq_cs:+.2f} % from ours; "
        "bench/bench_rf.py), so the gap is in what is integrated, not "
        "in the discretisation (halving both mesh sizes moves R/Q by under 0.2 %, "
        "tests/test_rf_cavity.py). Here V runs along the whole axis, beam pipes included; the "
        "fringe fields of the end cells reach into the pipes, where a particle at v = c sees them "
        "decelerating. Integrating V from the first to the last iris plane only gives "
        f"{r.r_over_q_iris_to_iris_ohm:.1f} Ohm "
        f"({100 * (r.r_over_q_iris_to_iris_ohm / TESLA_PUBLISHED['r_over_q_ohm'] - 1):+.2f} % from "
        "the published value), which suggests the published figure counts the cells only; the "
        "original convention is not stated in the sources at hand.",
        "",
    ]
    if heading:
        lines += [f"![{caption}]({name})\n" for caption, name in FIGURE_CAPTIONS]
    else:
        lines = lines[2:]
    return "\n".join(lines)
