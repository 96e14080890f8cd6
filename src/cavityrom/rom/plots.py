"""Figures of the ROM stage: Bode plot (ROM vs full FE vs analytic rod) and |b_i|, |c_i| bars."""

from __future__ import annotations

from pathlib import Path

import matplotlib.ticker
import numpy as np

from .._io import save_figure
from .._layout import fixed_margins, styled, subplots
from .model import ModalROM

__all__ = ["plot_bode", "plot_couplings"]



@styled
def plot_bode(path, check, rod_rom: ModalROM | None = None, title: str = "") -> Path:
    """Magnitude and phase of y/u: full FE (direct solve), ROM (eq. 33 + static correction), rod.

    ``check`` is a :class:`~cavityrom.rom.check.ResponseCheck`; the shaded bands are excluded
    from the 2 % comparison (+-3 % around resonances and anti-resonances).
    """
    f = check.frequencies_hz
    fig, (ax1, ax2, ax3) = subplots(3, 1, figsize=(8, 9), sharex=True,
                                        gridspec_kw={"height_ratios": [3, 2, 1.5]})
    ax1.loglog(f, np.abs(check.fe), "k-", lw=2.2, label="full FE (direct solve)")
    ax1.loglog(f, np.abs(check.rom), "C1--", lw=1.5, label="ROM + static correction")
    ax1.loglog(f, np.abs(check.rom_no_static), "C2:", lw=1.2, label="ROM, no static correction")
    if rod_rom is not None:
        h = rod_rom.frequency_response(f)
        ax1.loglog(f, np.abs(h), "C0-.", lw=1.0, label="uniform rod (c_eff fitted)")
    ax1.set_ylabel("|y/u| (m/N)")
    ax1.legend(fontsize=8)
    ax1.grid(True, which="both", alpha=0.3)
    ax2.semilogx(f, np.degrees(np.angle(check.fe)), "k-", lw=2.2)
    ax2.semilogx(f, np.degrees(np.angle(check.rom)), "C1--", lw=1.5)
    ax2.set_ylabel("phase (deg)")
    ax2.grid(True, which="both", alpha=0.3)
    ax3.semilogx(f, 100 * check.error, "C1-", lw=1.0)
    ax3.axhline(100 * check.tolerance, color="r", lw=0.8)
    ax3.set_ylim(0, 10)
    ax3.set_ylabel("| |ROM|/|FE| - 1 | (%)")
    ax3.set_xlabel("frequency (Hz)")
    ax3.grid(True, which="both", alpha=0.3)
    ax3.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    for x in np.concatenate([check.resonances_hz, check.antiresonances_hz]):
        for ax in (ax1, ax2, ax3):
            ax.axvspan(x * (1 - check.band), x * (1 + check.band), color="0.85", lw=0)
    ax1.set_title(title or "tuner force to left-end displacement")
    fixed_margins(fig, left=0.95, right=0.2, bottom=0.6, top=0.4, rows=3, hgap=0.15)
    return save_figure(fig, path, dpi=120)


@styled
def plot_couplings(path, rom: ModalROM, title: str = "") -> Path:
    """Bar chart of |b_i| and |c_i| per mode (mode frequency on the axis)."""
    k = rom.n_modes
    x = np.arange(k)
    fig, ax = subplots(figsize=(max(5, 0.7 * k + 3), 4))
    ax.bar(x - 0.2, np.abs(rom.b), 0.4, label="|b_i| (actuator, eq. 24)")
    ax.bar(x + 0.2, np.abs(rom.c), 0.4, label="|c_i| (sensor, eq. 29)")
    ax.set_xticks(x, [f"{fr:.1f}" for fr in rom.frequencies_hz], rotation=45)
    ax.set_xlabel("mode frequency (Hz)")
    if rom.normalisation == "sensor":
        ax.set_ylabel("|b_i| (N/N), |c_i| (m/m)")
        norm = "sensor-normalised modes"
    else:
        ax.set_ylabel("|b_i|, |c_i| (kg^-1/2)")
        norm = "modes with phi^T M phi = 1"
    ax.set_title(title or f"ROM couplings, {rom.bc} ({norm})")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    fixed_margins(fig, left=0.95, right=0.2, bottom=1.05, top=0.4)
    return save_figure(fig, path, dpi=120)
