"""``cavityrom rom``: the ROM of the longitudinal modes, checked against the full FE response.

Writes into ``--out``: ``rom.json`` (schema ``cavityrom.rom/1``), ``rom.mat`` (MATLAB),
``rom_rod.json`` (the paper's uniform rod, c_eff fitted to the first FE longitudinal mode),
``check.json`` / ``check.csv`` (ROM vs direct FE harmonic response), ``rod_table.csv`` (rod vs FE
frequencies), ``effective_mass.csv`` (fixed-free), ``bode.png``, ``couplings.png`` and
``summary.md``.

Examples
--------
``cavityrom rom --bc mid-fixed --modes 3 --out out/rom``
``cavityrom rom --bc fixed-free --fmax 1000 --normalisation sensor --out out/rom-ff``
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import numpy as np

from .._io import write_json, write_text
from .._progress import progress, step
from ..config import ACTUATED_SUPPORTS, Config
from ..errors import InputError
from .build import KEEP_CHOICES
from .model import ModalROM, check_rom_bc

__all__ = ["add_arguments", "run", "rom_options", "build_and_write", "spillover_rom"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``cavityrom rom`` (the common ones come from cli.py)."""
    parser.add_argument("--bc", metavar="NAME", help=f"support ({', '.join(ACTUATED_SUPPORTS)}; "
                        "default: rom.bc of the config)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--modes", type=int, metavar="K", help="keep K longitudinal modes (default: rom.modes)")
    group.add_argument("--fmax", type=float, metavar="HZ", help="keep the longitudinal modes up to HZ")
    parser.add_argument("--normalisation", choices=("mass", "sensor"),
                        help="mass (M = I) or sensor (c = [1 ... 1], eq. 30); default: rom.normalisation")
    parser.add_argument("--keep", choices=KEEP_CHOICES,
                        help="which longitudinal modes: all, driven, observed or driven-observed "
                        "(default: rom.keep)")
    parser.add_argument("--no-static-correction", action="store_true",
                        help="no residual-flexibility feedthrough")
    parser.add_argument("--check-frequencies", type=int, default=200, metavar="N",
                        help="frequencies of the ROM vs full FE check (>= 200 recommended; 0 = skip; "
                        "default: %(default)s)")


def _options(args: argparse.Namespace, config: Config):
    rc = config.rom
    bc = check_rom_bc(args.bc if args.bc is not None else rc.bc, "--bc")
    if args.modes is not None and args.modes <= 0:
        raise InputError("--modes", f"must be an integer > 0, got {args.modes}")
    if args.fmax is not None and not (np.isfinite(args.fmax) and args.fmax > 0):
        raise InputError("--fmax", f"must be > 0 Hz, got {args.fmax}")
    if args.modes is None and args.fmax is None:
        modes, fmax = (None, rc.fmax_hz) if rc.fmax_hz > 0 else (rc.modes, None)
    else:
        modes, fmax = args.modes, args.fmax
    if args.check_frequencies < 0:
        raise InputError("--check-frequencies", f"must be >= 0, got {args.check_frequencies}")
    return dict(bc=bc, modes=modes, fmax_hz=fmax, damping_ratio=rc.damping_ratio,
                normalisation=args.normalisation or rc.normalisation,
                keep=args.keep or rc.keep,
                static_correction=rc.static_correction and not args.no_static_correction)


def rom_options(config: Config, bc: str, check_frequencies: int = 0) -> dict:
    """The validated ROM options of ``config`` for support ``bc`` (as the command would use)."""
    return _options(argparse.Namespace(bc=bc, modes=None, fmax=None, normalisation=None, keep=None,
                                       no_static_correction=False,
                                       check_frequencies=check_frequencies), config)


def spillover_rom(system, config: Config, bc: str) -> ModalROM:
    """The full ROM of ``bc`` for the spillover check: every longitudinal mode up to
    ``control.spillover_fmax_hz``, no static correction, the other options of :func:`rom_options`.
    """
    from .build import build_rom

    opts = rom_options(config, bc)
    return build_rom(system, None, bc, fmax_hz=config.control.spillover_fmax_hz,
                     damping_ratio=opts["damping_ratio"], normalisation=opts["normalisation"],
                     static_correction=False, keep=opts["keep"],
                     source={"role": "spillover model", "config_digest": config.digest()})


def _csv(header: list[str], rows) -> str:
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    for row in rows:
        buf.write(",".join(f"{v:.10g}" if isinstance(v, float) else str(v) for v in row) + "\n")
    return buf.getvalue()


def run(args: argparse.Namespace, config: Config, out: Path) -> None:
    """Build, check and write the ROM (validates every option before writing anything)."""
    from ..fem import assemble
    from ..geometry import build_geometry, mesh_geometry

    opts = _options(args, config)
    bc = opts["bc"]
    geom = build_geometry(config.geometry)  # validates the geometry before any file is written

    with step(f"mesh ({config.mesh.size_mm} mm)"):
        cmesh = mesh_geometry(geom, config.mesh.size_mm)
        mesh, facets = cmesh.to_skfem()
    with step("assemble n = 0"):
        system = assemble(mesh, facets, config.material, harmonic=0)
    build_and_write(out, config, system, opts, args.check_frequencies)


def build_and_write(out: Path, config: Config, system, opts: dict, check_frequencies: int = 200,
                    mass_check_modes: int = 150):
    """Solve the n = 0 modes of ``opts["bc"]``, build and check the ROM, write every file.

    ``system`` is the n = 0 :class:`~cavityrom.fem.HarmonicSystem`; ``opts`` the validated
    options of :func:`_options` (``bc``, mode selection, normalisation, ...). Returns the ROM.
    """
    from ..fem import solve_modes
    from .analytic import UniformRod, rod_rom
    from .build import build_rom
    from .check import check_response, effective_mass_check, rod_table
    from .plots import plot_bode, plot_couplings

    bc = opts["bc"]
    count = max(config.modes.count, 40)
    # fixed-free also needs mass_check_modes modes for the effective-mass check: one solve for both
    n_solve = max(count, mass_check_modes) if bc == "fixed-free" else count
    with step(f"n = 0 modes, {bc} ({n_solve})"):
        sol = solve_modes(system, bc, n_solve)
    source = {"config": config.to_dict(), "config_digest": config.digest(),
              "mesh": {"size_mm": config.mesh.size_mm, "ndof": int(system.ndof)}}
    with step("build ROM"):
        rom = build_rom(system, sol, source=source, **opts)

    out.mkdir(parents=True, exist_ok=True)
    rom.save(out / "rom.json")
    rom.save_mat(out / "rom.mat")

    # the paper's uniform rod, c_eff from the first FE longitudinal mode of this support
    length = rom.source["length_m"]
    mass = rom.source["cavity_mass_kg"]
    f_long_all = _longitudinal_list(system, sol, bc, count)
    rod = UniformRod.fitted(bc, float(f_long_all[0]), length, mass)
    rod_model = rod_rom(rod, bc, rom.n_modes, damping_ratio=config.rom.damping_ratio,
                        normalisation=rom.normalisation, static_correction=opts["static_correction"],
                        source={"fitted_to_fe_hz": float(f_long_all[0])})
    rod_model.save(out / "rom_rod.json")
    table = rod_table({bc: f_long_all}, length, mass)
    write_text(out / "rod_table.csv", _csv(["bc", "mode", "fe_hz", "rod_hz", "rod_over_fe", "c_eff_m_s"],
                                            [[r[k] for k in ("bc", "mode", "fe_hz", "rod_hz", "rod_over_fe",
                                                              "c_eff_m_s")] for r in table]))
    check = None
    if check_frequencies > 0:
        with step(f"full FE harmonic response at {check_frequencies} frequencies"):
            check = check_response(system, rom, sol, n_frequencies=check_frequencies)
        write_json(out / "check.json", check.summary())
        write_text(out / "check.csv", _csv(
            ["frequency_hz", "fe_re", "fe_im", "rom_re", "rom_im", "rom_no_static_re", "rom_no_static_im",
             "compared", "error"],
            [[float(f), float(a.real), float(a.imag), float(b.real), float(b.imag), float(c.real),
              float(c.imag), int(m), float(e)] for f, a, b, c, m, e in
             zip(check.frequencies_hz, check.fe, check.rom, check.rom_no_static, check.mask, check.error)]))
        alpha = check.damping["alpha_per_s"]
        rod_plot = rod_model.replace(damping_ratio=alpha / (2 * rod_model.omega))
        plot_bode(out / "bode.png", check, rod_plot,
                  title=f"{bc}: tuner force to left-end displacement ({rom.n_modes} modes)")
    plot_couplings(out / "couplings.png", rom)
    mass_check = None
    if bc == "fixed-free":
        with step(f"effective axial masses ({mass_check_modes} n = 0 modes)"):
            mass_check = effective_mass_check(system, bc, count=mass_check_modes, result=sol)
        write_text(out / "effective_mass.csv", _csv(
            ["mode", "frequency_hz", "family", "effective_axial_mass_kg", "cumulative_fraction"],
            [[i + 1, float(f), fam, float(g), float(c)] for i, (f, fam, g, c) in enumerate(zip(
                mass_check["frequencies_hz"], mass_check["families"], mass_check["effective_axial_mass_kg"],
                mass_check["cumulative_fraction"]))]))
    write_text(out / "summary.md", _summary(rom, rod_model, table, check, mass_check))
    progress(f"rom: wrote {out}")
    return rom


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


def _summary(rom, rod_model, table, check, mass_check) -> str:
    lines = [f"# ROM: {rom.bc}, {rom.n_modes} longitudinal modes ({rom.normalisation} normalisation)", ""]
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
        lines += ["## Mid-fixed pairs (the two half-cavities)", "",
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
        lines += ["## Excluded n = 0 modes (up to the top kept mode)", ""]
        lines += [f"- {e['frequency_hz']:.2f} Hz: {e['reason']}" for e in excl]
        lines.append("")
    if check is not None:
        s = check.summary()
        lines += ["## ROM vs full FE harmonic response", "",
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
        lines += ["## Effective axial masses (fixed-free, base excitation)", "",
                  f"- {len(mass_check['frequencies_hz'])} n = 0 modes hold "
                  f"{100 * mass_check['fraction_reached']:.2f} % of the cavity mass "
                  f"({mass_check['cavity_mass_kg']:.4f} kg); longitudinal modes alone "
                  f"{100 * mass_check['longitudinal_fraction']:.2f} %",
                  f"- 90 % reached with {n90} modes ({mass_check['longitudinal_modes_to_90_percent']} "
                  "longitudinal)" if n90 else "- 90 % not reached", ""]
    lines += ["## Uniform rod (paper Table 1) vs FE longitudinal modes", "",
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
