"""Figures of the control stage, after the paper's Figs. 9-13, plus Bode, root locus, spillover.

All written with the Agg backend, axes labelled with units. Time traces in µm, forces in N.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._io import save_figure
from .._layout import fixed_margins, styled, subplots
from .disturbance import MEASURED_LINES_HZ

if TYPE_CHECKING:  # pragma: no cover
    from .curves import DetuningSpectrum, FrequencyCurves

__all__ = ["write_time_figures", "write_frequency_figures", "plot_detuning_spectrum"]

UM = 1e6
#: (colour, line style) of each loop of the Bode plot, by the names of
#: :func:`cavityrom.control.curves.frequency_curves`
BODE_STYLE = {"open loop": ("tab:blue", "-"), "observer-based": ("tab:red", "-"),
              "full-state": ("tab:green", ":"), "open loop, full model": ("0.5", "--"),
              "observer-based, full model": ("k", "--")}
#: (colour, marker) of each pole set of the spillover figure
POLE_STYLE = {"design on the full model": ("r", "."), "collocated velocity remedy": ("g", "+"),
              "open loop, full model": ("0.5", "s"), "design ROM": ("r", ".")}


def _save(fig, path: Path, **margins) -> Path:
    """Fixed margins (inches, :func:`~cavityrom._layout.fixed_margins`), then PNG at 100 dpi."""
    fixed_margins(fig, **{"left": 0.85, "right": 0.2, "bottom": 0.55, "top": 0.35, **margins})
    return save_figure(fig, path, dpi=100)


def _mode_share(rom, r, i):
    return rom.c[i] * r.states[i]


@styled
def write_time_figures(study, out: Path) -> list[Path]:
    """Figs. 9-13 of the paper: the time responses (disturbance and initial displacement)."""
    out = Path(out)
    rom = study.rom
    dist, init = study.disturbance, study.initial
    t = dist["open"].t
    paths = []

    fig, ax = subplots(figsize=(8, 3.5))
    ax.plot(t, dist["open"].y * UM, lw=0.7, color="tab:blue")
    ax.set(xlabel="time (s)", ylabel="end displacement y (µm)",
           title="Fig. 9: end displacement without control (measured microphonic lines)")
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig09_end_displacement_open.png"))

    fig, ax = subplots(figsize=(8, 3.5))
    ax.plot(t, dist["open"].y * UM, lw=0.7, color="tab:blue", label="without control")
    ax.plot(t, dist["closed"].y * UM, lw=0.7, color="tab:red", label="observer-based controller")
    if "full_closed" in dist:
        # an unstable full-model loop is not simulated; the run then holds the collocated remedy
        label = ("controller on the full model" if study.full_closed_loop.is_stable
                 else "collocated velocity remedy on the full model")
        ax.plot(t, dist["full_closed"].y * UM, lw=0.6, ls="--", color="k", label=label)
    ax.set(xlabel="time (s)", ylabel="end displacement y (µm)",
           title="Fig. 10: end displacement with the observer-based controller")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig10_end_displacement_closed.png"))

    fig, ax = subplots(figsize=(8, 3.5))
    ax.plot(t, dist["open"].d, lw=0.5, color="0.6", label="disturbance force d")
    ax.plot(t, dist["closed"].u, lw=0.7, color="tab:green", label="control force u")
    ax.set(xlabel="time (s)", ylabel="force (N)", title="Fig. 11: control input (tuner force)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig11_control_force.png"))

    ti = init["open"].t
    fig, ax = subplots(figsize=(8, 3.5))
    ax.plot(ti, _mode_share(rom, init["open"], 0) * UM, color="tab:blue", lw=0.8, label="without control")
    ax.plot(ti, _mode_share(rom, init["closed"], 0) * UM, color="tab:red", lw=0.8, label="with control")
    ax.set(xlabel="time (s)", ylabel="end displacement of mode 1, c₁δ₁ (µm)",
           title=f"Fig. 12: mode 1 ({rom.frequencies_hz[0]:.2f} Hz) from a 1 µm initial displacement")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig12_mode1.png"))

    k = min(rom.n_modes, 3)
    fig, axs = subplots(k, 1, figsize=(8, 2.4 * k), sharex=True, squeeze=False)
    for i in range(k):
        a = axs[i, 0]
        a.plot(ti, _mode_share(rom, init["open"], i) * UM, color="tab:blue", lw=0.8, label="without control")
        a.plot(ti, _mode_share(rom, init["closed"], i) * UM, color="tab:red", lw=0.8, label="with control")
        a.set_ylabel(f"mode {i + 1} (µm)")
        a.set_title(f"mode {i + 1}: {rom.frequencies_hz[i]:.2f} Hz", fontsize=9)
        a.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8, loc="upper right")
    axs[-1, 0].set_xlabel("time (s)")
    fig.suptitle("Fig. 13: end displacement per mode, without (blue) and with (red) control", fontsize=10)
    paths.append(_save(fig, out / "fig13_modes.png", rows=k, top=0.6, hgap=0.35))
    return paths


@styled
def write_frequency_figures(curves: FrequencyCurves, out: Path) -> list[Path]:
    """Bode plots of the loop and the controller, root locus, spillover poles.

    Parameters
    ----------
    curves : FrequencyCurves
        What to draw, from :func:`cavityrom.control.curves.frequency_curves`.
    out : Path
        Folder of ``bode.png``, ``controller.png``, ``root_locus.png`` and ``spillover.png``.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out)
    paths = []
    f = curves.bode_hz
    fig, (a1, a2) = subplots(2, 1, figsize=(8, 6), sharex=True)
    for name, h in curves.bode:
        col, ls = BODE_STYLE[name]
        a1.loglog(f, np.abs(h), color=col, ls=ls, lw=0.9, label=name)
        a2.semilogx(f, np.degrees(np.unwrap(np.angle(h))), color=col, ls=ls, lw=0.9)
    for fl in MEASURED_LINES_HZ:
        a1.axvline(fl, color="orange", lw=0.5, alpha=0.6)
    a1.set(ylabel="|y/d| (m/N)", title="Bode: end displacement per N of disturbance (orange: measured lines)")
    a2.set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    a1.legend(fontsize=7)
    a1.grid(alpha=0.3, which="both")
    a2.grid(alpha=0.3, which="both")
    paths.append(_save(fig, out / "bode.png", rows=2, hgap=0.15, left=0.95))

    fk, hk = curves.controller_hz, curves.controller
    fig, (a1, a2) = subplots(2, 1, figsize=(8, 5), sharex=True)
    a1.loglog(fk, np.abs(hk), color="tab:purple")
    a2.semilogx(fk, np.degrees(np.unwrap(np.angle(hk))), color="tab:purple")
    for fr in curves.mode_hz:
        a1.axvline(fr, color="0.5", lw=0.6, ls=":")
    a1.set(ylabel="|U/Y| (N/m)", title="Observer-based controller U(s)/Y(s) (eq. 77, evaluated in state-space form)")
    a2.set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    a1.grid(alpha=0.3, which="both")
    a2.grid(alpha=0.3, which="both")
    paths.append(_save(fig, out / "controller.png", rows=2, hgap=0.15, left=0.95))

    gam, fs, ob = curves.root_locus
    fig, ax = subplots(figsize=(7, 5))
    sc = None
    for poles, mk in ((fs, "o"), (ob, ".")):
        cols = np.repeat(np.log10(gam), poles.shape[1])
        sc = ax.scatter(poles.real.ravel() / (2 * np.pi), poles.imag.ravel() / (2 * np.pi), c=cols,
                        s=6 if mk == "." else 10, marker=mk, cmap="viridis")
    dp = curves.design_poles
    ax.plot(dp.real / (2 * np.pi), dp.imag / (2 * np.pi), "rx", ms=7, label="design gamma, observer-based")
    ol = curves.open_poles
    ax.plot(ol.real / (2 * np.pi), ol.imag / (2 * np.pi), "ks", mfc="none", ms=6, label="open loop")
    ax.axvline(0, color="k", lw=0.5)
    left = 1.3 * min(float(dp.real.min()), float(ol.real.min())) / (2 * np.pi)
    top = 1.3 * max(float(np.abs(dp.imag).max()), float(np.abs(ol.imag).max())) / (2 * np.pi)
    ax.set_xlim(left, -0.08 * left)
    ax.set_ylim(-top, top)
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="log10 gamma (N s/m)")
    ax.set(xlabel="Re s / 2π (Hz)", ylabel="Im s / 2π (Hz)",
           title="Root locus over gamma/100 ... 100 gamma (o full-state, · observer-based)")
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "root_locus.png", left=1.05, right=0.1))

    fig, (ax, az) = subplots(1, 2, figsize=(11, 4.5))
    if curves.spillover_stable is not None:
        ax.set_title(f"Spillover: closed-loop poles on the full model "
                     f"({'stable' if curves.spillover_stable else 'UNSTABLE'})", fontsize=10)
    else:
        ax.set_title("Closed-loop poles (no full model given: spillover not checked)", fontsize=10)
    for name, p, zeta in curves.pole_sets:
        col, mk = POLE_STYLE[name]
        ax.plot(p.real / (2 * np.pi), np.abs(p.imag) / (2 * np.pi), mk, color=col, mfc="none" if mk == "s" else col,
                ms=5, label=name)
        upper = p.imag > 0
        q, zq = p[upper], zeta[upper]
        az.semilogy(np.abs(q) / (2 * np.pi), np.maximum(np.abs(zq), 1e-6), mk, color=col,
                    mfc="none" if mk == "s" else col, ms=5, label=name)
        unstable = q.real >= 0
        if unstable.any():
            az.semilogy(np.abs(q[unstable]) / (2 * np.pi), np.maximum(zq[unstable] * -1, 1e-6), "kx", ms=8)
    ax.axvline(0, color="k", lw=0.6)
    ax.set(xlabel="Re s / 2π (Hz)", ylabel="|Im s| / 2π (Hz)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    az.set(xlabel="|s| / 2π (Hz)", ylabel="damping ratio ζ = −Re s/|s| (x: unstable, −ζ)",
           title="damping of every oscillatory pole", )
    az.title.set_fontsize(10)
    az.grid(alpha=0.3, which="both")
    paths.append(_save(fig, out / "spillover.png", cols=2, wgap=1.35, top=0.4))
    return paths


@styled
def plot_detuning_spectrum(spectrum: DetuningSpectrum, path: Path) -> Path:
    """|Δf/d| (Hz/N) open and closed loop, the measured lines' detuning, the half-bandwidth.

    Parameters
    ----------
    spectrum : DetuningSpectrum
        What to draw, from :func:`cavityrom.control.curves.detuning_spectrum`.
    path : Path
        The PNG file to write.

    Returns
    -------
    Path
        ``path``.
    """
    det = spectrum.summary
    f = spectrum.frequencies_hz
    amp = det["amplitude_n_each"]
    fig, ax = subplots(figsize=(8, 4.5))
    ax.loglog(f, np.abs(spectrum.open) * amp, color="tab:blue", lw=0.9,
              label=f"open loop, {amp:g} N disturbance")
    ax.loglog(f, np.abs(spectrum.closed) * amp, color="tab:red", lw=0.9,
              label="closed loop (observer-based controller)")
    lines = det["lines"]
    ax.plot([r["frequency_hz"] for r in lines], [r["open_peak_hz"] for r in lines], "o", color="tab:blue",
            ms=4, label="measured lines, open")
    ax.plot([r["frequency_hz"] for r in lines], [r["closed_peak_hz"] for r in lines], "s", color="tab:red",
            ms=4, label="measured lines, closed")
    if det.get("half_bandwidth_hz"):
        ax.axhline(det["half_bandwidth_hz"], color="k", ls="--", lw=0.8,
                   label=f"half-bandwidth f/(2 Q_L) = {det['half_bandwidth_hz']:.0f} Hz (Q_L = {det['loaded_q']:g}, assumed)")
    ax.set(xlabel="frequency (Hz)", ylabel="detuning peak amplitude (Hz)",
           title="Detuning of the pi mode: open vs closed loop")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return _save(fig, path)
