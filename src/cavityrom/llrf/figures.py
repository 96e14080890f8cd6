"""Figures of the llrf stage, made from an :class:`~cavityrom.llrf.study.LLRFResult`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import save_figure
from .._layout import styled
from .study import CASES, LLRFResult

__all__ = ["write_figures", "FIGURES"]

#: file -> caption
FIGURES = {
    "field_errors.png": "Amplitude and phase errors against time (CW), with the tolerance bands",
    "pulse.png": "A pulse: field amplitude, phase error and detuning, with and without the piezo "
                 "feedforward",
    "detuning_sources.png": "Detuning against time per source (CW, RF feedback)",
    "power.png": "Forward and reflected power (CW with RF feedback, and the pulse)",
    "error_spectra.png": "Amplitude spectra of the amplitude and phase errors (CW)",
    "resonance_curve.png": "The Lorentz-detuned (tilted) resonance curve at the gradient",
    "ponderomotive.png": "Ponderomotive stability: largest growth rate against the static detuning",
    "lorentz_modes.png": "K_L per mechanical mode and the partial sums against the static K_L",
}


#: the most points of a plotted time series (min/max of each bin keeps the envelope)
MAX_POINTS = 4000


def _figure(rows: int = 1, cols: int = 1, **kw):
    from matplotlib.figure import Figure

    from .._layout import fixed_margins

    fig = Figure(figsize=kw.pop("figsize", (9, 3.2 * rows)))
    axes = fig.subplots(rows, cols, squeeze=False, **kw)
    fixed_margins(fig, rows=rows, cols=cols, left=0.95, right=0.2, bottom=0.55, top=0.35,
                  hgap=0.45, wgap=0.8)
    return fig, axes


def _envelope(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At most :data:`MAX_POINTS` points: each bin's minimum and maximum, in time order."""
    if t.size <= MAX_POINTS:
        return t, y
    bins = MAX_POINTS // 2
    width = -(-t.size // bins)
    pad = bins * width - t.size           # the last bin repeats the last sample
    tb = np.concatenate([t, np.full(pad, t[-1])]).reshape(bins, width)
    yb = np.concatenate([y, np.full(pad, y[-1])]).reshape(bins, width)
    lo = np.argmin(np.nan_to_num(yb, nan=np.inf), axis=1)
    hi = np.argmax(np.nan_to_num(yb, nan=-np.inf), axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(bins)
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return tt, yy


def _plot(ax, s: dict, key_or_values, *args, **kw):
    """A time series of a case (ms on the axis), thinned to its envelope."""
    y = s[key_or_values] if isinstance(key_or_values, str) else key_or_values
    ax.plot(*_envelope(s["time_s"] * 1e3, np.asarray(y, dtype=float)), *args, **kw)


def plot_field_errors(r: LLRFResult, path: Path) -> Path:
    fig, ax = _figure(2, 1, sharex=True)
    tol = r.tolerances
    for name in ("open_loop", "rf_feedback", "rf_feedback_mechanical"):
        if name in r.signals:
            s = r.signals[name]
            _plot(ax[0, 0], s, "amplitude_error_percent", lw=0.7, label=CASES[name])
            _plot(ax[1, 0], s, "phase_error_deg", lw=0.7)
    for a, band, unit in ((ax[0, 0], tol["amplitude_rms_percent"], "%"),
                          (ax[1, 0], tol["phase_rms_deg"], "deg")):
        a.axhspan(-band, band, color="g", alpha=0.15, label=f"tolerance (rms) ±{band:g} {unit}")
        a.set_yscale("symlog", linthresh=band / 10)
    ax[0, 0].set_ylabel("amplitude error (%)")
    ax[1, 0].set_ylabel("phase error (deg)")
    ax[1, 0].set_xlabel("time (ms)")
    ax[0, 0].legend(fontsize=7, loc="upper right")
    ax[0, 0].set_title("Field errors, CW")
    return save_figure(fig, path)


def plot_pulse(r: LLRFResult, path: Path) -> Path:
    fig, ax = _figure(3, 1, sharex=True, figsize=(9, 8))
    for name in ("pulsed", "pulsed_piezo"):
        s = r.signals[name]
        _plot(ax[0, 0], s, "amplitude_mv", lw=0.8, label=CASES[name])
        _plot(ax[1, 0], s, np.where(s["flattop"], s["phase_error_deg"], np.nan), lw=0.8)
        _plot(ax[2, 0], s, "detuning_hz", lw=0.8)
    s = r.signals["pulsed"]
    _plot(ax[2, 0], s, "detuning_lorentz_hz", "k:", lw=0.8, label="Lorentz part (no piezo)")
    for a in ax[:, 0]:
        a.axvspan(r.piezo["timeline_ms"]["fill_end"], r.piezo["timeline_ms"]["flattop_end"],
                  color="0.9", zorder=0)
    ax[0, 0].set_ylabel("|V| (MV)")
    ax[1, 0].set_ylabel("phase error (deg)\nflat top")
    ax[2, 0].set_ylabel("detuning (Hz)")
    ax[2, 0].set_xlabel("time (ms); grey: flat top")
    ax[0, 0].legend(fontsize=7)
    ax[2, 0].legend(fontsize=7)
    ax[0, 0].set_title("Pulsed operation: fill, flat top, decay")
    return save_figure(fig, path)


def plot_detuning_sources(r: LLRFResult, path: Path) -> Path:
    fig, ax = _figure(1, 1)
    s = r.signals["rf_feedback"]
    for key, value in s.items():
        if key.startswith("detuning_") and key.endswith("_hz") and np.any(value):
            _plot(ax[0, 0], s, value, lw=0.7, label=key[len("detuning_"):-3])
    _plot(ax[0, 0], s, "detuning_hz", "k", lw=0.9, label="total")
    ax[0, 0].set_xlabel("time (ms)")
    ax[0, 0].set_ylabel("detuning (Hz)")
    ax[0, 0].legend(fontsize=7, ncol=3)
    ax[0, 0].set_title("Detuning per source (CW, RF feedback)")
    return save_figure(fig, path)


def plot_power(r: LLRFResult, path: Path) -> Path:
    fig, ax = _figure(1, 2, figsize=(11, 3.6))
    for a, name in ((ax[0, 0], "rf_feedback"), (ax[0, 1], "pulsed")):
        s = r.signals[name]
        _plot(a, s, "forward_power_kw", lw=0.8, label="forward")
        _plot(a, s, "reflected_power_kw", lw=0.8, label="reflected")
        a.set_xlabel("time (ms)")
        a.set_ylabel("power (kW)")
        a.set_title(CASES[name], fontsize=9)
        a.legend(fontsize=7)
    return save_figure(fig, path)


def plot_error_spectra(r: LLRFResult, path: Path) -> Path:
    fig, ax = _figure(2, 1, sharex=True)
    for name in ("open_loop", "rf_feedback", "rf_feedback_mechanical"):
        if name not in r.signals:
            continue
        s = r.signals[name]
        dt = float(s["time_s"][1] - s["time_s"][0])
        f = np.fft.rfftfreq(s["time_s"].size, dt)
        for a, key in ((ax[0, 0], "amplitude_error_percent"), (ax[1, 0], "phase_error_deg")):
            x = np.nan_to_num(s[key] - np.nanmean(s[key]))
            spec = 2 * np.abs(np.fft.rfft(x * np.hanning(x.size))) / (0.5 * x.size)
            keep = np.unique(np.geomspace(1, f.size - 1, MAX_POINTS).astype(int))
            a.loglog(f[keep], spec[keep], lw=0.6, label=CASES[name])
    ax[0, 0].set_ylabel("amplitude error (%)")
    ax[1, 0].set_ylabel("phase error (deg)")
    ax[1, 0].set_xlabel("frequency (Hz)")
    ax[0, 0].legend(fontsize=7)
    ax[0, 0].set_title("Amplitude spectra of the field errors (Hann window), CW")
    return save_figure(fig, path)


def plot_resonance(r: LLRFResult, path: Path) -> Path:
    fig, ax = _figure(1, 1, figsize=(7, 4.5))
    x = r.resonance["x_half_bandwidths"]
    roots = r.resonance["roots"]
    for j in range(roots.shape[1]):
        ax[0, 0].plot(x, np.sqrt(roots[:, j]), ".", ms=1.5, color="C0")
    ax[0, 0].plot(x, 1 / np.sqrt(1 + x**2), "k--", lw=0.7, label="without Lorentz force")
    ax[0, 0].set_xlabel("static detuning / half-bandwidth")
    ax[0, 0].set_ylabel("|V| / V on resonance")
    ax[0, 0].set_title(f"Tilted resonance at the gradient: K_L Eacc^2/f_half = "
                       f"{r.resonance['kappa']:.3g} ("
                       + ("bistable" if r.resonance["bistable"] else "single-valued") + ")",
                       fontsize=9)
    ax[0, 0].legend(fontsize=8)
    return save_figure(fig, path)


def plot_ponderomotive(r: LLRFResult, path: Path) -> Path:
    fig, ax = _figure(1, 1, figsize=(7, 4.5))
    p = r.ponderomotive
    off = np.asarray(p["offsets_hz"])
    m = np.asarray(p["max_real_per_s"])
    for j in range(m.shape[1]):
        ax[0, 0].plot(off, m[:, j], ".-", ms=2, lw=0.6, label=f"steady state {j + 1}")
    ax[0, 0].axhline(0, color="k", lw=0.6)
    ax[0, 0].axvline(p["operating_tuner_offset_hz"], color="r", ls="--", lw=0.8,
                     label="operating point")
    ax[0, 0].set_xlabel("tuner offset of the cavity from the RF (Hz; the Lorentz detuning comes on top)")
    ax[0, 0].set_ylabel("largest Re(eigenvalue) (1/s)")
    ax[0, 0].set_title("Ponderomotive stability, the operating point's generator drive held "
                       "(> 0: unstable)", fontsize=9)
    ax[0, 0].legend(fontsize=7)
    return save_figure(fig, path)


def plot_lorentz_modes(r: LLRFResult, path: Path) -> Path:
    fig, ax = _figure(1, 2, figsize=(11, 3.8))
    modes = r.lorentz["modes"]
    f = np.array([m["frequency_hz"] for m in modes])
    k = np.array([m["lorentz_coefficient_hz_per_mv_m2"] for m in modes])
    c = np.array([m["cumulative_hz_per_mv_m2"] for m in modes])
    ax[0, 0].bar(np.arange(f.size), k)
    ax[0, 0].set_xticks(np.arange(f.size), [f"{v:.0f}" for v in f], rotation=90, fontsize=7)
    ax[0, 0].set_xlabel("mode frequency (Hz)")
    ax[0, 0].set_ylabel("K_L,i (Hz/(MV/m)^2)")
    ax[0, 1].plot(f, c, "o-", ms=3, label="partial sum of the modes")
    static = r.lorentz["lorentz_coefficient_static_hz_per_mv_m2"]
    if static is not None:
        ax[0, 1].axhline(static, color="r", ls="--", label=f"static solve ({static:.3g})")
    ax[0, 1].set_xlabel("modes up to (Hz)")
    ax[0, 1].set_ylabel("K_L (Hz/(MV/m)^2)")
    ax[0, 1].legend(fontsize=7)
    ax[0, 0].set_title(f"Lorentz-force detuning per mode ({r.lorentz['support']})", fontsize=9)
    return save_figure(fig, path)


_PLOTS = {"field_errors.png": plot_field_errors, "pulse.png": plot_pulse,
          "detuning_sources.png": plot_detuning_sources, "power.png": plot_power,
          "error_spectra.png": plot_error_spectra, "resonance_curve.png": plot_resonance,
          "ponderomotive.png": plot_ponderomotive, "lorentz_modes.png": plot_lorentz_modes}


@styled
def write_figures(r: LLRFResult, folder: str | Path, names: list[str] | None = None) -> list[Path]:
    """The figures of :data:`FIGURES` (or those ``names``) into ``folder``."""
    folder = Path(folder)
    return [_PLOTS[name](r, folder / name) for name in (names or list(_PLOTS))]
