"""Every check of a command that can fail, run before its first progress line and its first file.

:func:`preflight` is what ``cavityrom.cli.main`` calls between loading the config and running the
command: the output folder, the input files the options name (ROM, mesh, modes folder), the
resource budget (:mod:`cavityrom.budget`) and the geometry's feasibility. A refusal is one
:class:`~cavityrom.errors.InputError` naming the option, file or key. The checks read the
options as a plain mapping (``vars(args)``) and call the same library functions the commands
call later, so they cannot disagree with them.

Examples
--------
>>> from cavityrom.config import load_config
>>> preflight("geometry", load_config(), {"out": ""})
Traceback (most recent call last):
...
cavityrom.errors.InputError: --out: must name a folder, got an empty string
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from .config import MAX_DESIGN_ROM_MODES, Config, validate_value
from .errors import InputError
from .outdir import check_out_dir

__all__ = ["preflight", "check_rom_file"]

logger = logging.getLogger(__name__)


#: command-line options that bound the work, and their largest values
TABLE2_MAX_FMAX_HZ = 5000.0     # the listing doubles its mode count until it reaches fmax


def check_rom_file(path: Any, parameter: str, max_modes: int):
    """Load a ROM file (:meth:`ModalROM.load`, which validates it) with a bound on its modes."""
    from .rom.model import ModalROM

    if path is None:
        return None
    p = Path(path)
    if not p.exists():
        raise InputError(parameter, f"no such file: {p}")
    if not p.is_file():
        raise InputError(parameter, f"{p} is not a file")
    return ModalROM.load(p, max_modes=max_modes)


def _control(config: Config, options: Mapping[str, Any]) -> str | None:
    """``control``: the ROM files, the gain, the observer poles against the ROM; the command's
    geometry when it builds the ROMs (returned as the budget's command, or None)."""
    from .control.lyapunov import check_gamma
    from .control.observer import poles_from_pairs, validate_poles
    from .rom.model import MAX_ROM_MODES, check_rom_bc

    if options.get("gamma") is not None:
        check_gamma(options["gamma"], "--gamma")
    rom = check_rom_file(options.get("rom"), "--rom", MAX_DESIGN_ROM_MODES)
    full = check_rom_file(options.get("full_rom"), "--full-rom", MAX_ROM_MODES)
    if rom is not None and full is not None and full.bc != rom.bc:
        raise InputError("--full-rom", f"support {full.bc!r} differs from the design ROM's {rom.bc!r}")
    if rom is not None:
        _check_distinct_frequencies(rom, str(options["rom"]))
        if config.control.observer_poles:
            validate_poles(poles_from_pairs(config.control.observer_poles), 2 * rom.n_modes)
        return None
    check_rom_bc(options.get("bc") or config.rom.bc, "--bc")
    _check_pole_set(config)
    return "control"


def _check_pole_set(config: Config) -> None:
    """Observer poles given without a ROM at hand (``run``, ``control --bc``): left half-plane,
    distinct, conjugate pairs, and their count when the ROM's size is fixed by ``rom.modes``
    (with ``rom.fmax_hz`` it is known only once the ROM is built, where the control stage
    checks it)."""
    from .control.observer import poles_from_pairs, validate_poles

    if config.control.observer_poles:
        poles = poles_from_pairs(config.control.observer_poles)
        fixed = config.rom.fmax_hz <= 0
        validate_poles(poles, 2 * config.rom.modes if fixed else poles.size)


def _check_distinct_frequencies(rom, where: str) -> None:
    """One end sensor cannot observe (nor the observer poles tell apart) two modes of one
    frequency: refuse such a design ROM naming the file, before the design names its poles."""
    import numpy as np

    from .control.observer import DISTINCT_RELATIVE

    f = rom.frequencies_hz
    order = np.argsort(f)
    gaps = np.diff(f[order]) <= DISTINCT_RELATIVE * f[order][1:]
    if np.any(gaps):
        k = int(np.argmax(gaps))
        i, j = sorted((int(order[k]), int(order[k + 1])))
        raise InputError(f"{where}: frequencies_hz", f"modes {i + 1} and {j + 1} share the frequency "
                                                     f"{f[i]:g} Hz: one end sensor cannot observe "
                                                     "both; keep one of them")


def _modes_config(config: Config, options: Mapping[str, Any]):
    """The ``[modes]`` section with ``--harmonics``/``--count``/``--bc`` applied (as the command)."""
    from .fem.command import modes_config_from_args

    keys = ("harmonics", "count", "bc")
    return modes_config_from_args(SimpleNamespace(**{k: options.get(k) for k in keys}), config)


def preflight(command: str, config: Config, options: Mapping[str, Any]) -> None:
    """Run every check of ``command`` that can fail, before any work, message or file.

    Parameters
    ----------
    command : str
        ``geometry``, ``modes``, ``table2``, ``rom``, ``control``, ``rf``, ``detuning``,
        ``calibrate`` or ``run``.
    config : Config
        The loaded (validated) configuration.
    options : mapping
        The command's options (``vars(args)``): ``out`` and those of the command
        (``rom``, ``full_rom``, ``mesh``, ``modes``, ``harmonics``, ``count``, ``bc``, ``gamma``).

    Raises
    ------
    InputError
        The first failed check: output folder, an input file, the budget, the geometry.
    """
    from .budget import check_budget

    check_out_dir(options.get("out"))
    modes = None
    unknowns = None
    budget_command: str | None = command
    if command == "control":
        budget_command = _control(config, options)
    elif command == "modes":
        modes = _modes_config(config, options)
        if options.get("mesh") is not None:
            from .geometry import CavityMesh

            mesh_file = Path(options["mesh"])
            if not mesh_file.is_file():
                raise InputError("--mesh", f"no such file: {mesh_file}")
            from .budget import check_mesh_harmonics

            mesh = CavityMesh.load(mesh_file)
            check_mesh_harmonics(modes.harmonics, mesh.nodes, mesh.triangles, str(mesh_file))
            unknowns = 3 * mesh.n_nodes
    elif command == "table2":
        _check_table2(config, options)
    elif command == "rom":
        from .rom.options import check_rom_options
        check_rom_options(options)
    elif command == "calibrate":  # targets, --vary and the box of the bounds, before the budget
        from .calibrate.command import prepare_job

        prepare_job(config, options.get("targets"), options.get("vary") or [],
                    options.get("workers", 0), options.get("scheduler"), options.get("step", 0.01),
                    options.get("max_iterations", 30))
    elif command == "detuning":
        from .detuning.command import check_options

        check_options(config, options)
        if options.get("modes") is not None:
            _load_modes_folder(options["modes"])
    elif command == "run":
        _check_pole_set(config)
    if budget_command is None:
        return
    check_budget(config, budget_command, modes=modes, unknowns=unknowns)
    if unknowns is None:  # the command builds the geometry: its feasibility, silently, now
        from .geometry import build_geometry

        build_geometry(config.geometry)


def _check_table2(config: Config, options: Mapping[str, Any]) -> None:
    """``table2``: its options, and a ``--modes DIR`` that is readable and covers the table."""
    from .compare.stage import check_same_model, validate_options

    fmax, supports = validate_options(config.modes.supports, options.get("fmax_hz"),
                                      options.get("sensitivity_step", 0.05),
                                      options.get("sensitivity_size_mm"))
    if fmax > TABLE2_MAX_FMAX_HZ:
        raise InputError("--fmax-hz", f"must be at most {TABLE2_MAX_FMAX_HZ:g} Hz (the listing "
                                      f"compares with Table 2, which ends at 342.29 Hz), got {fmax:g}")
    size = options.get("sensitivity_size_mm")
    if size is not None and not options.get("no_sensitivity"):
        from dataclasses import replace

        from .budget import check_budget

        validate_value("mesh.size_mm", size, "--sensitivity-size-mm")
        try:
            check_budget(replace(config, mesh=replace(config.mesh, size_mm=float(size))), "modes")
        except InputError as exc:
            raise InputError("--sensitivity-size-mm", exc.message) from None
    if options.get("modes") is not None:
        check_same_model(_load_modes_folder(options["modes"]), config, "--modes")


def _load_modes_folder(folder: Any):
    """``table2``/``detuning --modes DIR``: a readable ``modes.json`` (and ``modes.npz``)."""
    from .fem import ModalResult

    d = Path(folder)
    if not d.is_dir():
        raise InputError("--modes", f"{d} is not a folder written by `cavityrom modes`")
    try:
        return ModalResult.load(d)
    except InputError:
        raise
    except Exception as exc:  # a corrupted modes.npz (zip, pickle or shape errors)
        reason = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise InputError(str(d), f"cannot be read as a `cavityrom modes` folder: {reason}") from None
