"""Figures of the detuning stage, made from a :class:`~cavityrom.detuning.DetuningResult`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import save_figure
from .._layout import subplots
from .analysis import DetuningResult

__all__ = ["plot_wall", "plot_end_stiffness", "plot_mode_detuning", "plot_slater_check",
           "write_figures", "figure_captions"]


def plot_wall(r: DetuningResult, path: str | Path) -> Path:
    """Radiation pressure and the normal wall displacement along the wall, at Eacc = 1 MV/m."""
    p = r.wall_profile
    z = np.asarray(p["z_m"]) * 1e3
    fig, (a1, a2) = subplots(2, 1, figsize=(9, 6), sharex=True)
    a1.plot(z, p["pressure_pa_at_1mv_m"], ".", ms=2)
    a1.axhline(0, color="k", lw=0.5)
    a1.set_ylabel("radiation pressure p (Pa)\nat Eacc = 1 MV/m")
    a1.set_title("p = (mu0 H^2 - eps0 E^2)/4: > 0 pushes the wall out of the vacuum")
    a2.plot(z, np.asarray(p["normal_displacement_m_at_1mv_m"]) * 1e12, ".", ms=2, label="both ends clamped")
    a2.plot(z, np.asarray(p["normal_displacement_one_free_m_at_1mv_m"]) * 1e12, ".", ms=2,
            label="left end free, right clamped")
    a2.axhline(0, color="k", lw=0.5)
    a2.set_xlabel("z (mm)")
    a2.set_ylabel("normal displacement u.n (pm)\nat Eacc = 1 MV/m")
    a2.legend()
    return save_figure(fig, path)


def plot_end_stiffness(r: DetuningResult, path: str | Path) -> Path:
    """K_L against the stiffness of the axial spring at the left end (right end clamped)."""
    k = np.array([row["k_end_n_per_m"] for row in r.lorentz_vs_end_stiffness])
    kl = np.array([row["lorentz_coefficient_hz_per_mv_m2"] for row in r.lorentz_vs_end_stiffness])
    c = r.lorentz_coefficient_hz_per_mv_m2
    fig, ax = subplots(figsize=(7, 4.5))
    ax.semilogx(k, kl, "o-", ms=3, label="spring k_end at the left end, right end clamped")
    ax.axhline(c["both-clamped"], color="g", ls="--", label=f"both ends clamped ({c['both-clamped']:.2f})")
    ax.axhline(c["one-free"], color="r", ls=":", label=f"left end free ({c['one-free']:.2f})")
    if r.end_spring_n_per_m:
        ax.axvline(r.end_spring_n_per_m, color="k", lw=0.8, label="supports.end_spring_n_per_m")
    ax.set_xlabel("end stiffness k_end (N/m)")
    ax.set_ylabel("K_L (Hz/(MV/m)^2)")
    ax.set_title("Lorentz-force detuning coefficient against the end support's stiffness")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return save_figure(fig, path)


def plot_mode_detuning(r: DetuningResult, path: str | Path) -> Path:
    """Per n = 0 elastic mode: Hz per unit modal coordinate and Hz per µm of left-end motion."""
    rows = [m for m in r.mode_detuning if m["family"] != "torsional"]
    bcs = list(dict.fromkeys(m["bc"] for m in rows))
    fig, (a1, a2) = subplots(2, 1, figsize=(10, 6.5))
    width = 0.8 / max(len(bcs), 1)
    for j, bc in enumerate(bcs):
        sel = [m for m in rows if m["bc"] == bc]
        x = np.arange(len(sel)) + j * width
        a1.bar(x, [abs(m["detuning_hz_per_unit"]) for m in sel], width, label=bc)
        a2.bar(x, [abs(m["detuning_hz_per_um"] or 0.0) for m in sel], width, label=bc)
    a1.set_yscale("log")
    a1.set_ylabel("|g^T phi| (Hz per m kg^1/2)")
    a1.set_title("Detuning per n = 0 mode (mass-normalised coordinate); n >= 1 modes: 0 to first order")
    a2.set_ylabel("|detuning| per um of\nleft-end motion (Hz/um)")
    a2.set_xlabel("n = 0 elastic mode (longitudinal and radial; torsional modes do not detune), ascending f")
    for a in (a1, a2):
        a.legend(fontsize=8)
    return save_figure(fig, path)


def plot_slater_check(r: DetuningResult, path: str | Path) -> Path:
    """Re-solved over Slater's detuning against the amplitude of the wall displacement."""
    fig, ax = subplots(figsize=(7, 4.5))
    for name, case in r.slater_check["cases"].items():
        a = [row["amplitude_m"] for row in case["amplitudes"]]
        ax.semilogx(a, [row["one_sided_over_slater"] for row in case["amplitudes"]], "o-",
                    label=f"{name}: (f(a) - f0) / (a Slater)")
        if case["amplitudes"][0]["central_hz_per_m"] is not None:
            ax.semilogx(a, [1 + row["relative_difference"] for row in case["amplitudes"]], "x--",
                        label=f"{name}: central difference / Slater")
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlabel("peak wall displacement a (m)")
    ax.set_ylabel("re-solve / Slater (1)")
    ax.set_title("Direct re-solve on the moved vacuum mesh against Slater")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def figure_captions(r: DetuningResult) -> list[tuple[str, str]]:
    """(caption, file name) of the figures :func:`write_figures` writes."""
    out = [("Radiation pressure and normal wall displacement along the wall (Eacc = 1 MV/m)", "wall_pressure.png"),
           ("K_L against the end-support stiffness k_end", "lorentz_vs_end_stiffness.png"),
           ("Detuning per mechanical mode", "mode_detuning.png")]
    if r.slater_check:
        out.append(("Slater against the direct re-solve, by amplitude", "slater_check.png"))
    return out


def write_figures(r: DetuningResult, folder: str | Path) -> list[Path]:
    folder = Path(folder)
    draw = {"wall_pressure.png": plot_wall, "lorentz_vs_end_stiffness.png": plot_end_stiffness,
            "mode_detuning.png": plot_mode_detuning, "slater_check.png": plot_slater_check}
    return [draw[name](r, folder / name) for _, name in figure_captions(r)]
