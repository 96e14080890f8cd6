"""The control stage's record, :class:`ControlResult` (design + analysis), and its summary.

``design.json`` holds both: the :class:`~cavityrom.control.design.ControllerDesign` and the
analysis blocks of :meth:`~cavityrom.control.study.ControlStudy.analysis_dict` (closed-loop poles,
attenuation, actuator demand, spillover). :func:`summary_markdown` renders either a fresh
study's record or one loaded from ``design.json``, so the report never depends on parsed text.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import read_json
from .design import ControllerDesign

__all__ = ["ControlResult", "summary_markdown", "FIGURES", "DETUNING_FIGURE", "figures_of"]

#: (caption, file name) of the control stage's figures
FIGURES = (
    ("Fig. 9: end displacement, open loop (measured lines)", "fig09_end_displacement_open.png"),
    ("Fig. 10: end displacement, closed loop", "fig10_end_displacement_closed.png"),
    ("Fig. 11: control force", "fig11_control_force.png"),
    ("Fig. 12: first mode, open and closed loop", "fig12_mode1.png"),
    ("Fig. 13: every kept mode, open and closed loop", "fig13_modes.png"),
    ("Disturbance to end displacement, open and closed loop", "bode.png"),
    ("Controller frequency response", "controller.png"),
    ("Closed-loop poles against gamma", "root_locus.png"),
    ("Spillover: the design closed around the full model", "spillover.png"),
)
#: written when the ROM carries the detuning row
DETUNING_FIGURE = ("Detuning of the pi mode per N of disturbance, open and closed loop, with the "
                   "half-bandwidth", "detuning_spectrum.png")


def figures_of(analysis: dict[str, Any]) -> tuple[tuple[str, str], ...]:
    """The figures of a control record (the detuning spectrum only when it was computed)."""
    return FIGURES + ((DETUNING_FIGURE,) if analysis.get("detuning_hz") else ())


def _detuning_lines(det: dict[str, Any], h: str) -> list[str]:
    hbw = det.get("half_bandwidth_hz")
    out = ["", f"{h} Detuning of the pi mode (Hz), open and closed loop", "",
           f"Measured lines of {det['amplitude_n_each']:g} N each entering as the tuner force; "
           f"half-bandwidth f/(2 Q_L) = {hbw:.1f} Hz with the **assumed** Q_L = {det['loaded_q']:g} "
           "(`rf.loaded_q`). Detuning = Slater's row on the modal state plus its static correction, "
           f"on {det.get('model', 'the design ROM')}.", "",
           "| line (Hz) | open peak (Hz) | open rms (Hz) | closed peak (Hz) | closed rms (Hz) | "
           "open / half-bw | closed / half-bw |", "|---|---|---|---|---|---|---|"]
    for r in det["lines"]:
        out.append(f"| {r['frequency_hz']:.3f} | {r['open_peak_hz']:.4g} | {r['open_rms_hz']:.4g} | "
                   f"{r['closed_peak_hz']:.4g} | {r['closed_rms_hz']:.4g} | "
                   f"{r['open_over_half_bandwidth']:.3g} | {r['closed_over_half_bandwidth']:.3g} |")
    tot = det["lines_rms_total_hz"]
    out += ["", f"- all lines together (steady state): rms {tot['open']:.4g} Hz open, {tot['closed']:.4g} Hz closed"]
    sim = det.get("simulated")
    if sim:
        out.append(f"- simulated (with the start-up transient): rms {sim['open']['rms_hz']:.4g} / "
                   f"{sim['closed']['rms_hz']:.4g} Hz, peak {sim['open']['peak_hz']:.4g} / "
                   f"{sim['closed']['peak_hz']:.4g} Hz (open / closed)")
    return out


@dataclass
class ControlResult:
    """A controller design and the analysis of its loops (what ``design.json`` holds)."""

    design: ControllerDesign
    analysis: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def load(cls, folder: str | Path) -> "ControlResult":
        path = Path(folder) / "design.json"
        return cls(design=ControllerDesign.load(path), analysis=read_json(path))


def _db(x: float | None) -> str:
    return "inf dB" if x is None else f"{x:.1f} dB"


def _loop_line(fig: dict[str, Any]) -> str:
    txt = (f"- **{fig['name']}** ({fig['setting']}): {'stable' if fig['stable'] else 'UNSTABLE'}, "
           f"spectral abscissa {fig['spectral_abscissa_per_s']:.4g} 1/s")
    if fig["unstable_poles_hz"]:
        txt += ", unstable poles at " + ", ".join(f"{f:.1f}" for f in fig["unstable_poles_hz"]) + " Hz"
    if fig["stable"]:
        txt += ", attenuation at the kept modes " + ", ".join(
            f"{a:.1f}" for a in fig["attenuation_modes_db"]) + " dB"
    return txt


def summary_markdown(result: Any, heading: bool = True) -> str:
    """The control stage summary as Markdown, from ``result.design`` and ``result.analysis``."""
    d, a = result.design, result.analysis
    rom = d.rom
    h = "##" if heading else "###"
    lines = ["# Control stage: observer-based Lyapunov controller", ""] if heading else []
    lines.append(f"Design ROM: `{rom.bc}`, {rom.n_modes} modes at "
                 + ", ".join(f"{f:.2f}" for f in rom.frequencies_hz) + " Hz, damping "
                 + ", ".join(f"{z:g}" for z in rom.damping_ratio) + ".")
    lines.append("")
    lines.append("Control law: u = -gamma b^T d(delta)/dt with the velocity estimated by the "
                 "observer (the paper's eqs. 46/52 print delta; displacement feedback adds no "
                 "damping). V = 1/2 d'^T M d' + 1/2 d^T K d, dV/dt = -d'^T D d' - gamma (b^T d')^2 <= 0.")
    lines.append("")
    att = a["attenuation_db"]["modes"]
    sp = a.get("spillover")
    finite = [m["frequency_response"] for m in att if m["frequency_response"] is not None]
    finite_sim = [m["steady_state_simulation"] for m in att if m["steady_state_simulation"] is not None]
    verdict = (f"**Verdict**: worst attenuation at a kept mode {min(finite, default=np.inf):.1f} dB "
               f"(simulation {min(finite_sim, default=np.inf):.1f} dB); ")
    if sp is None:
        verdict += "spillover not checked."
    else:
        verdict += ("stable on the full model" if sp["stable"] else
                    "**UNSTABLE on the full model** (see Spillover for remedies)") + \
            (f" ({sp['full_model_modes']} modes, margin "
             f"{-sp['design_on_full_model']['spectral_abscissa_per_s']:.4g} 1/s).")
    lines += [verdict, ""]
    cl = a["closed_loop_design"]
    lines.append(f"- gamma = {d.gamma:.6g} N s/m ({d.gamma_source})")
    lines.append(f"- observer: {d.observer.kind}, poles (Hz, damping): "
                 + ", ".join(f"{abs(p) / 2 / np.pi:.1f}/{-p.real / abs(p):.2f}"
                             for p in d.observer.poles if p.imag >= 0))
    lines.append(f"- closed loop on the design ROM: {'stable' if cl['stable'] else 'UNSTABLE'}, "
                 f"slowest decay {-cl['spectral_abscissa_per_s']:.4g} 1/s")
    lines += ["", f"{h} Controllability and observability (modal + PBH tests)", "",
              "| mode | f (Hz) | b rel. | c rel. | PBH ctrb | PBH obsv | verdict |",
              "|---|---|---|---|---|---|---|"]
    for m in d.controllability.modes:
        lines.append(f"| {m.index} | {m.frequency_hz:.3f} | {m.b_relative:.3g} | {m.c_relative:.3g} | "
                     f"{m.pbh_controllability:.2e} | {m.pbh_observability:.2e} | "
                     f"{m.controllable}, {m.observable} |")
    rep = d.controllability
    lines += ["", f"Kalman rank (not used for the verdict): controllability {rep.kalman_ctrb_rank} "
              f"(condition {rep.kalman_ctrb_condition:.1e}), observability {rep.kalman_obsv_rank} "
              f"(condition {rep.kalman_obsv_condition:.1e}) of {2 * rom.n_modes}."]
    lines += ["", f"{h} Attenuation of the end displacement", "",
              "| mode | f (Hz) | observer-based (freq. resp.) | (simulation) | full-state |",
              "|---|---|---|---|---|"]
    for m in att:
        lines.append(f"| {m['mode']} | {m['frequency_hz']:.3f} | {_db(m['frequency_response'])} | "
                     f"{_db(m['steady_state_simulation'])} | {_db(m['full_state_feedback'])} |")
    full_lines = (sp or {}).get("design_on_full_model", {}).get("attenuation_lines_db") or []
    lines += ["", "| measured line (Hz) | attenuation, design ROM |" + (" full model |" if full_lines else ""),
              "|---|---|" + ("---|" if full_lines else "")]
    for j, row in enumerate(a["attenuation_db"]["measured_lines"]):
        text = f"| {row['frequency_hz']:.3f} | {_db(row['design_rom'])} |"
        if full_lines:
            text += f" {_db(full_lines[j])} |"
        lines.append(text)
    lines += ["", f"{h} Actuator demand (measured lines, "
              f"{a['disturbance']['amplitude_n_each']:g} N each)", ""]
    for k, v in a["actuator_demand"].items():
        lines.append(f"- {k}: peak force {v['force_peak_n']:.3g} N (rms {v['force_rms_n']:.3g} N), "
                     f"peak stroke {v['stroke_peak_m'] * 1e6:.3g} um, peak stroke rate "
                     f"{v['stroke_rate_peak_m_per_s'] * 1e3:.3g} mm/s, peak power {v['power_peak_w']:.3g} W")
    if a.get("detuning_hz"):
        lines += _detuning_lines(a["detuning_hz"], h)
    lines += ["", f"{h} Spillover (design closed around the full model)", ""]
    if sp is None:
        lines.append("Not checked: no full model given (`--full-rom FILE`, or `--bc NAME`).")
    else:
        rem = sp["remedies"]
        lines.append(f"Full model: {sp['full_model_modes']} modes up to {sp['full_model_fmax_hz']:.1f} Hz.")
        if rem["lower_observer_bandwidth"] is None:
            lines.append("- lower observer bandwidth: no stable scaling of the observer poles found (x 0.9 ... 0.2)")
        if rem["rolloff"] is None:
            lines.append("- roll-off: no second-order low-pass with cut-off 1.5 ... 8 x the highest kept "
                         "mode keeps this loop stable (its phase lag destabilises it)")
        for fig in (sp["design_on_full_model"], rem["lower_observer_bandwidth"], rem["rolloff"],
                    rem["collocated_velocity_sensing"]):
            if fig is not None:
                lines.append(_loop_line(fig))
        if not sp["stable"]:
            lines += ["", "The default design is **unstable on the full model** (spillover). "
                      "Use one of the stable remedies above."]
    notes = list(d.warnings) + list(a.get("notes", []))
    if notes:
        lines += ["", f"{h} Warnings and notes", ""] + [f"- {w}" for w in notes]
    lines += ["", "Figures: " + ", ".join(f"`{n}`" for _, n in figures_of(a)), ""]
    return "\n".join(lines)
