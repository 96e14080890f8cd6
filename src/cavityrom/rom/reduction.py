"""The rom stage's core: :func:`reduce` a modal result to a ROM, :func:`analyse` it against the
full FE model and the paper's rod, and the :class:`RomAnalysis` artifact with its files.

Every function takes the fem stage's :class:`~cavityrom.fem.ModalResult` (whose assembled
n = 0 system it reuses: no re-meshing) and the ``[rom]`` section (a Config or a ConfigPart).

Examples
--------
>>> from cavityrom.config import load_config
>>> from cavityrom.geometry import build
>>> from cavityrom.fem import solve
>>> cfg = load_config(overrides=["geometry.cells=0", "mesh.size_mm=2.8", "modes.harmonics=[0]",
...                              "modes.count=4", 'modes.supports=["fixed-free"]'])
>>> rom = reduce(solve(build(cfg), cfg), cfg, bc="fixed-free")
>>> rom.n_modes, rom.bc
(3, 'fixed-free')
"""

from __future__ import annotations

import io
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import read_json, write_json, write_text
from .._progress import timed
from ..errors import InputError
from ..stage import section_dict
from .model import ModalROM, check_rom_bc

__all__ = ["rom_options", "reduce", "spillover_model", "detuning_plant", "spillover_solution",
           "analyse", "RomAnalysis", "summary_markdown", "MIN_SOLVED_MODES"]

logger = logging.getLogger(__name__)

#: n = 0 modes solved at least for a ROM (the selection needs the longitudinal ones among them)
MIN_SOLVED_MODES = 40


def rom_options(rom_config: Any, bc: str | None = None, modes: int | None = None,
                fmax_hz: float | None = None, normalisation: str | None = None,
                keep: str | None = None, static_correction: bool | None = None,
                parameter: str = "rom.bc") -> dict[str, Any]:
    """The options of :func:`~cavityrom.rom.build.build_rom` from ``[rom]``, with overrides.

    ``modes`` and ``fmax_hz`` override the section's mode selection (at most one of them).
    """
    bc = check_rom_bc(rom_config.bc if bc is None else bc, parameter)
    if modes is not None and fmax_hz is not None:
        raise InputError("--modes", "give the number of modes or --fmax, not both")
    if modes is None and fmax_hz is None:
        modes, fmax_hz = (None, rom_config.fmax_hz) if rom_config.fmax_hz > 0 else (rom_config.modes, None)
    return dict(bc=bc, modes=modes, fmax_hz=fmax_hz, damping_ratio=rom_config.damping_ratio,
                normalisation=normalisation or rom_config.normalisation,
                keep=keep or rom_config.keep,
                static_correction=rom_config.static_correction if static_correction is None
                else static_correction)


def _source(modal, system, rom_config: Any) -> dict[str, Any]:
    """Provenance: the config sections the ROM rests on (no others)."""
    config = {k: modal.config[k] for k in ("geometry", "mesh", "material") if k in modal.config}
    config["rom"] = section_dict(rom_config)
    return {"config": config,
            "mesh": {"size_mm": modal.config.get("mesh", {}).get("size_mm"),
                     "ndof": int(system.ndof)}}


def _solved_count(modal) -> int:
    return max(int(modal.config.get("modes", {}).get("count", 0)), MIN_SOLVED_MODES)


def _g(detuning) -> np.ndarray | None:
    """Slater's vector from a DetuningResult (or the vector itself, or None)."""
    return getattr(detuning, "g", detuning)


def _loads(detuning) -> dict[str, Any]:
    """The wall loads of a DetuningResult as :func:`~cavityrom.rom.build.build_rom` arguments
    (none for a bare Slater vector or no detuning stage)."""
    return {"lorentz_load": getattr(detuning, "lorentz_load", None),
            "pressure_load": getattr(detuning, "helium_load", None)}


def _detuning_source(detuning) -> dict[str, Any]:
    """What the control stage needs of the RF side: f_pi, the assumed Q_L, the half-bandwidth."""
    if not hasattr(detuning, "half_bandwidth_hz"):
        return {}
    return {"detuning": {"pi_mode_frequency_hz": detuning.pi_mode_frequency_hz,
                         "loaded_q": detuning.loaded_q, "half_bandwidth_hz": detuning.half_bandwidth_hz,
                         "row": "Slater's vector of the detuning stage on each mode shape"}}


def reduce(modal, config: Any, bc: str | None = None, solution=None, detuning=None,
           **options: Any) -> ModalROM:
    """The ROM of the longitudinal n = 0 modes of ``bc`` (paper eqs. 18-38, plus damping).

    Parameters
    ----------
    modal : ModalResult
        From :func:`cavityrom.fem.solve` (or :func:`cavityrom.fem.operators`); its n = 0 system
        is reused.
    config : Config or ConfigPart
        Reads ``rom`` (mode selection, damping, normalisation, static correction, keep).
    bc : str, optional
        Support (default ``rom.bc``); ``fixed-fixed`` cannot be actuated and is refused.
    solution : EigenSolution, optional
        n = 0 modes of ``bc`` already solved on ``modal.system(0)``.
    detuning : DetuningResult, optional
        The detuning stage's artifact (:func:`cavityrom.detuning.analyse`): adds the detuning
        output row (Hz) from its Slater vector.
    **options
        Overrides of :func:`rom_options` (``modes``, ``fmax_hz``, ``normalisation``, ...).

    Returns
    -------
    ModalROM
    """
    from .build import build_rom

    opts = rom_options(config.rom, bc, **options)
    system = modal.support_system(0, opts["bc"])
    with timed(logger, f"build ROM ({opts['bc']})"):
        return build_rom(system, solution, source={**_source(modal, system, config.rom),
                                                   **_detuning_source(detuning)},
                         detuning=_g(detuning), **_loads(detuning), **opts)


def spillover_solution(modal, config: Any, bc: str | None = None):
    """The n = 0 modes of ``bc`` up to 1.05 ``control.spillover_fmax_hz`` (one solve, counted by
    Sylvester's inertia), shared by :func:`spillover_model` and :func:`detuning_plant`."""
    from ..fem import solve_modes
    from .build import elastic_modes_below

    bc = check_rom_bc(config.rom.bc if bc is None else bc)
    system = modal.support_system(0, bc)
    count = elastic_modes_below(system, bc, 1.05 * config.control.spillover_fmax_hz) + 4
    with timed(logger, f"n = 0 modes, {bc}: solving {count} (up to the spillover bound)"):
        return solve_modes(system, bc, count)


def spillover_model(modal, config: Any, bc: str | None = None, detuning=None,
                    solution=None) -> ModalROM:
    """The full ROM of ``bc`` for the spillover check: every longitudinal mode up to
    ``control.spillover_fmax_hz``, no static correction, the other options of ``[rom]``."""
    from .build import build_rom

    opts = rom_options(config.rom, bc)
    opts.update(modes=None, fmax_hz=config.control.spillover_fmax_hz, static_correction=False)
    system = modal.support_system(0, opts["bc"])
    source = {**_source(modal, system, config.rom), **_detuning_source(detuning), "role": "spillover model",
              "spillover_fmax_hz": config.control.spillover_fmax_hz}
    with timed(logger, f"full ROM of {opts['bc']} up to {opts['fmax_hz']:g} Hz (spillover model)"):
        return build_rom(system, solution, source=source, detuning=_g(detuning),
                         **_loads(detuning), **opts)


def detuning_plant(modal, config: Any, bc: str | None = None, detuning=None,
                   solution=None) -> ModalROM | None:
    """The plant that judges a loop in Hz: every longitudinal mode of ``bc`` that the tuner
    *drives* up to ``control.spillover_fmax_hz``, whether the end sensor sees it or not, with the
    detuning row and its static correction (mass-normalised). None without a detuning artifact.

    The design ROM keeps the modes the left-end sensor sees (``rom.keep``). A mid-fixed cavity is
    two half-cavities: the right half's modes are driven by the squeeze and detune the π mode as
    much as the left half's, but the sensor does not see them, so the design ROM's detuning output
    misses them (measured on the TESLA cavity: 92 % low next to 143 Hz). The control stage closes
    the designed controller around this plant for its detuning figures.

    Parameters
    ----------
    modal : ModalResult
        The modes stage's artifact (its n = 0 operators and modes of ``bc``).
    config : Config or ConfigPart
        Reads ``rom`` (damping, keep) and ``control.spillover_fmax_hz`` (the band kept).
    bc : str, optional
        Support (default ``rom.bc``).
    detuning : DetuningResult, optional
        The detuning artifact (Slater's vector, the Lorentz and helium loads); None gives None.
    solution : optional
        Modes of ``bc`` already solved to the band (else solved here).

    Returns
    -------
    ModalROM or None
        Every driven longitudinal mode up to the band, with the detuning row (Hz per unit modal
        coordinate) and the input vectors of the tuner, the Lorentz force and the helium pressure.
    """
    from .build import build_rom

    if _g(detuning) is None:
        return None
    opts = rom_options(config.rom, bc, keep="all" if config.rom.keep == "all" else "driven",
                       normalisation="mass", static_correction=True)
    opts.update(modes=None, fmax_hz=config.control.spillover_fmax_hz)
    system = modal.support_system(0, opts["bc"])
    source = {**_source(modal, system, config.rom), **_detuning_source(detuning),
              "role": "detuning plant (every longitudinal mode driven by the tuner, the Lorentz force "
                      "or the helium pressure, seen by the sensor or not)",
              "spillover_fmax_hz": config.control.spillover_fmax_hz}
    with timed(logger, f"detuning plant of {opts['bc']} up to {opts['fmax_hz']:g} Hz"):
        return build_rom(system, solution, source=source, detuning=_g(detuning), **_loads(detuning),
                         driven_by="any", **opts)


@dataclass
class RomAnalysis:
    """A design ROM with what the rom stage checked it against.

    Attributes
    ----------
    rom : ModalROM
    rod : ModalROM
        The paper's uniform rod (Table 1), wave speed fitted to the first FE longitudinal mode.
    rod_table : list of dict
        Rod against FE longitudinal frequencies.
    check_summary : dict or None
        ROM against the direct FE harmonic response (:meth:`ResponseCheck.summary`).
    mass_check : dict or None
        Effective axial masses (fixed-free).
    check : ResponseCheck or None
        The response arrays (only in a freshly computed analysis; needed for its figures).
    """

    rom: ModalROM
    rod: ModalROM
    rod_table: list[dict]
    check_summary: dict | None
    mass_check: dict | None
    check: Any = None

    FIGURES = (("Tuner force to left-end displacement: ROM, full FE response and the rod",
                "bode.png"), ("Input and output couplings b, c per mode", "couplings.png"))

    def save(self, folder: str | Path) -> list[Path]:
        """``rom.json``, ``rom.mat``, ``rom_rod.json``, ``rom_checks.json``, ``check.json``,
        ``check.csv``, ``rod_table.csv``, ``effective_mass.csv``, figures and ``summary.md``."""
        from .plots import plot_bode, plot_couplings

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        rom = self.rom
        paths = [rom.save(folder / "rom.json"), rom.save_mat(folder / "rom.mat"),
                 self.rod.save(folder / "rom_rod.json"),
                 write_json(folder / "rom_checks.json",
                            {"rod_table": self.rod_table, "effective_mass": self.mass_check}),
                 write_text(folder / "rod_table.csv", _csv(
                     ["bc", "mode", "fe_hz", "rod_hz", "rod_over_fe", "c_eff_m_s"],
                     [[r[k] for k in ("bc", "mode", "fe_hz", "rod_hz", "rod_over_fe", "c_eff_m_s")]
                      for r in self.rod_table]))]
        check = self.check
        if check is not None:
            paths.append(write_json(folder / "check.json", self.check_summary))
            paths.append(write_text(folder / "check.csv", _csv(
                ["frequency_hz", "fe_re", "fe_im", "rom_re", "rom_im", "rom_no_static_re",
                 "rom_no_static_im", "compared", "error"],
                [[float(f), float(a.real), float(a.imag), float(b.real), float(b.imag),
                  float(c.real), float(c.imag), int(m), float(e)] for f, a, b, c, m, e in
                 zip(check.frequencies_hz, check.fe, check.rom, check.rom_no_static, check.mask,
                     check.error)])))
            alpha = check.damping["alpha_per_s"]
            rod_plot = self.rod.replace(damping_ratio=alpha / (2 * self.rod.omega))
            paths.append(plot_bode(folder / "bode.png", check, rod_plot,
                                   title=f"{rom.bc}: tuner force to left-end displacement "
                                         f"({rom.n_modes} modes)"))
        paths.append(plot_couplings(folder / "couplings.png", rom))
        mc = self.mass_check
        if mc is not None:
            paths.append(write_text(folder / "effective_mass.csv", _csv(
                ["mode", "frequency_hz", "family", "effective_axial_mass_kg", "cumulative_fraction"],
                [[i + 1, float(f), fam, float(g), float(c)] for i, (f, fam, g, c) in enumerate(zip(
                    mc["frequencies_hz"], mc["families"], mc["effective_axial_mass_kg"],
                    mc["cumulative_fraction"]))])))
        paths.append(write_text(folder / "summary.md", summary_markdown(self)))
        logger.info("rom: wrote %s", folder)
        return paths

    @classmethod
    def load(cls, folder: str | Path) -> "RomAnalysis":
        folder = Path(folder)
        checks = read_json(folder / "rom_checks.json")
        summary = read_json(folder / "check.json") if (folder / "check.json").is_file() else None
        return cls(rom=ModalROM.load(folder / "rom.json"), rod=ModalROM.load(folder / "rom_rod.json"),
                   rod_table=checks["rod_table"], check_summary=summary,
                   mass_check=checks["effective_mass"])

    def figures(self) -> list[tuple[str, str]]:
        """(caption, file name) of the figures :meth:`save` writes."""
        return [f for f in self.FIGURES if f[1] != "bode.png" or self.check_summary is not None]


def analyse(modal, config: Any, bc: str | None = None, check_frequencies: int = 200,
            mass_check_modes: int = 150, detuning=None, **options: Any) -> RomAnalysis:
    """Build the ROM of ``bc`` and check it: full FE harmonic response, the paper's rod, and
    (fixed-free) the effective axial masses.

    Parameters
    ----------
    modal : ModalResult
    config : Config or ConfigPart
        Reads ``rom``.
    bc : str, optional
        Support (default ``rom.bc``).
    check_frequencies : int
        Frequencies of the direct FE response check (0 = skip).
    mass_check_modes : int
        n = 0 modes of the fixed-free effective-mass check.
    detuning : DetuningResult, optional
        Adds the detuning output row (see :func:`reduce`).
    **options
        Overrides of :func:`rom_options`.

    Returns
    -------
    RomAnalysis
    """
    from .analytic import UniformRod, rod_rom
    from .check import check_response, effective_mass_check, rod_table

    opts = rom_options(config.rom, bc, **options)
    bc = opts["bc"]
    if check_frequencies < 0:
        raise InputError("--check-frequencies", f"must be >= 0, got {check_frequencies}")
    system = modal.support_system(0, bc)
    count = _solved_count(modal)
    # fixed-free also needs mass_check_modes modes for the effective-mass check: one solve for both
    n_solve = max(count, mass_check_modes) if bc == "fixed-free" else count
    with timed(logger, f"n = 0 modes, {bc} ({n_solve})"):
        sol = modal.solve(bc, 0, n_solve)
    rom = reduce(modal, config, bc=bc, solution=sol, detuning=detuning, **options)
    length, mass = rom.source["length_m"], rom.source["cavity_mass_kg"]
    f_long_all = _longitudinal_list(system, sol, bc, count)
    rod = rod_rom(UniformRod.fitted(bc, float(f_long_all[0]), length, mass), bc, rom.n_modes,
                  damping_ratio=opts["damping_ratio"], normalisation=rom.normalisation,
                  static_correction=opts["static_correction"],
                  source={"fitted_to_fe_hz": float(f_long_all[0])})
    check = None
    if check_frequencies > 0:
        with timed(logger, f"full FE harmonic response at {check_frequencies} frequencies"):
            check = check_response(system, rom, sol, n_frequencies=check_frequencies)
    mass_check = None
    if bc == "fixed-free":
        with timed(logger, f"effective axial masses ({mass_check_modes} n = 0 modes)"):
            mass_check = effective_mass_check(system, bc, count=mass_check_modes, result=sol)
    return RomAnalysis(rom=rom, rod=rod, rod_table=rod_table({bc: f_long_all}, length, mass),
                       check_summary=None if check is None else check.summary(),
                       mass_check=mass_check, check=check)


def _csv(header: list[str], rows) -> str:
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    for row in rows:
        buf.write(",".join(f"{v:.10g}" if isinstance(v, float) else str(v) for v in row) + "\n")
    return buf.getvalue()


def _longitudinal_list(system, sol, bc: str, count: int) -> np.ndarray:
    """FE longitudinal frequencies among the lowest ``count`` elastic modes of ``sol``, for the rod
    table (mid-fixed: the left-half member of each pair)."""
    from .boundary import mid_plane_z
    from .selection import classify_n0, half_of

    k = count + int(sol.rigid.sum())
    sol = sol._replace(frequencies_hz=sol.frequencies_hz[:k], shapes=sol.shapes[:, :k],
                       rigid=sol.rigid[:k])
    info = classify_n0(system, sol.shapes, sol.rigid)
    idx = [i for i, m in enumerate(info) if m["family"] == "longitudinal"]
    f = sol.frequencies_hz[idx]
    if bc == "mid-fixed":
        halves = half_of(system, sol.shapes[:, idx], mid_plane_z(system))
        f = f[[h != "right" for h in halves]]
    return np.asarray(f)


def summary_markdown(analysis: RomAnalysis, heading: bool = True) -> str:
    """The rom stage summary (couplings, pairs, exclusions, checks, rod table) as Markdown."""
    rom, rod_model, table = analysis.rom, analysis.rod, analysis.rod_table
    s, mass_check = analysis.check_summary, analysis.mass_check
    h = "##" if heading else "###"
    lines = [f"# ROM: {rom.bc}, {rom.n_modes} longitudinal modes ({rom.normalisation} normalisation)",
             ""] if heading else []
    src = rom.source
    lines += [f"- actuation: {src.get('actuation')}", f"- sensor: {src.get('sensor')}",
              f"- modes kept: {src['selection']['keep']}; damping ratio {rom.damping_ratio[0]:g}; "
              f"static feedthrough {rom.feedthrough_m_per_n:.4e} m/N "
              f"(full static compliance {src['static_compliance_m_per_n']:.4e} m/N)",
              f"- cavity mass {src['cavity_mass_kg']:.4f} kg, length {src['length_m']:.4f} m, "
              f"{src['ndof']} unknowns", ""]
    lines += ["| # | f (Hz) | b | c | axial KE share | eff. axial mass (kg) | end motion | half |",
              "|---|---|---|---|---|---|---|---|"]
    for i, (f, b, c, m) in enumerate(zip(rom.frequencies_hz, rom.b, rom.c, rom.mode_info)):
        lines.append(f"| {i + 1} | {f:.2f} | {b:.4g} | {c:.4g} | {m['energy_share']['z']:.3f} | "
                     f"{m['effective_axial_mass_kg']:.4g} | {m['end_motion']} | {m.get('half', '-')} |")
    lines.append("")
    if src.get("pairs"):
        lines += [f"{h} Mid-fixed pairs (the two half-cavities)", "",
                  "| f (Hz) | halves | |b| rel. | |c| rel. | split |", "|---|---|---|---|---|"]
        for p in src["pairs"]:
            lines.append(f"| {p['frequencies_hz'][0]:.2f} / {p['frequencies_hz'][1]:.2f} | "
                         f"{p['halves'][0]} / {p['halves'][1]} | {p['b_relative'][0]:.3f} / "
                         f"{p['b_relative'][1]:.3f} | {p['c_relative'][0]:.2e} / {p['c_relative'][1]:.2e} | "
                         f"{p['split_relative']:.2e} |")
        lines += ["", "The squeeze drives both members (each through its own end face); only the "
                  "left-half member moves the left-end sensor.", ""]
    excl = src.get("excluded_modes", [])
    if excl:
        lines += [f"{h} Excluded n = 0 modes (up to the top kept mode)", ""]
        lines += [f"- {e['frequency_hz']:.2f} Hz: {e['reason']}" for e in excl]
        lines.append("")
    if s is not None:
        lines += [f"{h} ROM vs full FE harmonic response", "",
                  f"- {s['n_frequencies']} frequencies up to the top mode {s['top_mode_hz']:.2f} Hz, "
                  f"{s['n_compared']} outside +-{100 * s['band_relative']:.0f} % bands around "
                  "resonances and anti-resonances",
                  f"- damping: {s['damping']['model']} (alpha = {s['damping']['alpha_per_s']:.4g} 1/s), "
                  "the ROM's damping ratios set to the same modal values",
                  f"- largest magnitude error outside the bands: {100 * s['max_error']:.2f} % with static "
                  f"correction, {100 * s['max_error_without_static_correction']:.2f} % without",
                  f"- within {100 * s['tolerance']:.0f} % up to {s['valid_up_to_hz']:.1f} Hz", ""]
        if s["valid_up_to_hz"] < s["top_mode_hz"]:
            lines += ["Above that the error grows next to anti-resonances, where |y/u| passes through "
                      "zero: the omitted modes respond there with w^2-dependent terms that a constant "
                      "feedthrough cannot hold. Keep more modes (e.g. `--fmax` beyond the second "
                      "longitudinal band, about 2.6 kHz for the TESLA cavity) to meet the tolerance up "
                      "to the top mode; see bode.png.", ""]
    if mass_check is not None:
        n90 = mass_check["modes_to_90_percent"]
        lines += [f"{h} Effective axial masses (fixed-free, base excitation)", "",
                  f"- {len(mass_check['frequencies_hz'])} n = 0 modes hold "
                  f"{100 * mass_check['fraction_reached']:.2f} % of the cavity mass "
                  f"({mass_check['cavity_mass_kg']:.4f} kg); longitudinal modes alone "
                  f"{100 * mass_check['longitudinal_fraction']:.2f} %",
                  f"- 90 % reached with {n90} modes ({mass_check['longitudinal_modes_to_90_percent']} "
                  "longitudinal)" if n90 else "- 90 % not reached", ""]
    lines += [f"{h} Uniform rod (paper Table 1) vs FE longitudinal modes", "",
              f"c_eff = {rod_model.source['wave_speed_m_s']:.2f} m/s fitted to the first FE mode", "",
              "| mode | FE (Hz) | rod (Hz) | rod / FE |", "|---|---|---|---|"]
    lines += [f"| {r['mode']} | {r['fe_hz']:.2f} | {r['rod_hz']:.2f} | {r['rod_over_fe']:.3f} |" for r in table]
    bad = [r for r in table if abs(r["rod_over_fe"] - 1) > 0.05]
    if bad:
        lines += ["", f"The rod picture is off by more than 5 % from mode {bad[0]['mode']} "
                  f"({bad[0]['fe_hz']:.1f} Hz) on: the cells make the cavity a periodic structure whose "
                  "longitudinal frequencies bend away from the rod's straight line (a pass band)."]
    lines += ["", "Files: rom.json, rom.mat, rom_rod.json, check.json, check.csv, rod_table.csv, "
              "bode.png, couplings.png" + (", effective_mass.csv" if mass_check else ""), ""]
    return "\n".join(lines)
