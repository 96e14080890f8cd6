"""Resource guard: estimate the size, memory and time of a job before doing it, refuse it over budget.

The estimate needs only the config (no Gmsh, no assembly), so a job that would not fit is refused
in well under a second, with the estimate and the key that drives it in the message.

Model (fitted to the default TESLA cavity on the 2-core reference machine, meshes of 2.8 to
0.5 mm, 2 000 to 55 000 triangles; ``bench/bench_budget.py`` prints the estimate against the
measurement):

- triangles ``E = 2.6 L t / (h min(h, t)) + 0.3 L / h`` for a wall of thickness ``t`` along an
  inner contour of length ``L`` meshed with target size ``h`` (equilateral triangles of side
  ``h``: 4/sqrt(3) = 2.3 per h^2, plus the boundary layer); rings add their plate area;
- nodes of the quadratic mesh ``2 E + 2 L / h``; unknowns per harmonic ``N = 3 nodes``;
- peak memory ``0.3 GB + 8 kB N (1 + 0.15 log2(N / 2e5))`` (COO assembly, the sparse LU of the
  shift-invert solve) plus 8 bytes per unknown and stored mode shape; Gmsh ``1.5 kB`` per triangle;
- time: meshing ``5e-5 s`` per triangle; assembly ``1.2e-5 N (N / 54117)^0.45 s`` per harmonic;
  eigen solve ``0.85 (N / 54117)^1.5 (k + 10) / 22 s`` for k modes.

The default budget is 80 % of the memory available when the command starts (``/proc/meminfo``
``MemAvailable``, else ``os.sysconf``; at least 2 GB, or half the machine) and 3600 s of
estimated FE time; ``[limits]`` raises them (``--set limits.memory_gb=64``).

Examples
--------
>>> from cavityrom.config import load_config
>>> est = estimate_work(load_config(), harmonics=None)
>>> 6000 < est.elements < 9000, 45000 < est.unknowns < 65000     # measured: 7556, 54117
(True, True)
>>> check_budget(load_config(overrides=["geometry.cells=1000"]), "geometry",
...              lambda cfg: [estimate_work(cfg, extra=("mesh", "smallest analysis"))])
Traceback (most recent call last):
...
cavityrom.errors.InputError: geometry.cells: ...
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path

from .config import Config, GeometryConfig, ModesConfig
from .errors import InputError

__all__ = ["WorkEstimate", "contour_length_mm", "smallest_radius_mm", "max_resolved_harmonic",
           "check_harmonics", "check_mesh_harmonics", "estimate_work", "combine", "check_budget",
           "memory_budget_gb", "time_budget_s", "available_memory_gb", "check_mode_count",
           "EXTRA_WORK"]

#: kinds of work besides the eigen solves of ``harmonics`` that :func:`estimate_work` counts
EXTRA_WORK = ("mesh", "smallest analysis", "sensitivity", "n = 2 probe", "support ROMs",
              "response check")

logger = logging.getLogger(__name__)

_MB = 1e-3  # GB per MB
_N_REF = 54117  # unknowns per harmonic of the default mesh (reference of the time model)
#: elements per circumferential wavelength at the smallest wall radius (harmonic resolution)
ELEMENTS_PER_WAVELENGTH = 4
DEFAULT_TIME_BUDGET_S = 3600.0
MEMORY_FRACTION = 0.8
#: jobs estimated below this (GB) always fit the automatic budget
SMALL_JOB_GB = 2.0

# ---------------------------------------------------------------------------- geometry sizes
def _half_cells(cfg: GeometryConfig) -> list:
    from .geometry.cavity import HALF_CELL_SECTIONS
    from .geometry.halfcell import solve_half_cell

    if cfg.cells == 0:
        return []
    names = ["end_left", "end_right"] + (["mid"] if cfg.cells >= 2 else [])
    attr = {"mid": "mid_cell", "end_left": "end_cell_left", "end_right": "end_cell_right"}
    return [(name, solve_half_cell(getattr(cfg, attr[name]), HALF_CELL_SECTIONS[name])) for name in names]


def contour_length_mm(cfg: GeometryConfig) -> float:
    """Length of the inner contour, mm, from the three solved half-cells (no full geometry).

    ``L = pipes + left + right + (2 cells - 2) mid`` half-cell contour lengths; exact (the same
    segments :func:`cavityrom.geometry.build_geometry` places), at the cost of three half-cells.
    """
    length = float(sum(cfg.beam_pipe_length_mm))
    for name, hc in _half_cells(cfg):
        seg = sum(s.length() for s in hc.segments)
        length += seg * (2 * cfg.cells - 2 if name == "mid" else 1)
    return length


def smallest_radius_mm(cfg: GeometryConfig) -> float:
    """Smallest radius of the inner contour: the beam pipe, or the smallest iris radius."""
    radii = [cfg.beam_pipe_radius_mm]
    if cfg.cells >= 1:
        radii += [cfg.end_cell_left.Ri, cfg.end_cell_right.Ri]
    if cfg.cells >= 2:
        radii.append(cfg.mid_cell.Ri)
    return float(min(radii))


def max_resolved_harmonic(cfg: GeometryConfig, size_mm: float) -> int:
    """Largest Fourier harmonic the mesh resolves: ``floor(2 pi r_min / (4 h))``.

    A mode of harmonic n has the circumferential wavelength ``2 pi r / n``; at the smallest wall
    radius ``r_min`` it must span :data:`ELEMENTS_PER_WAVELENGTH` elements of size ``h``, or the
    deformation it couples into the r-z section varies faster than the elements can follow
    (and, once ``2 pi r / n`` nears the wall thickness, the shell is no longer thin).
    """
    return _resolved_harmonic(smallest_radius_mm(cfg), size_mm)


def _resolved_harmonic(r_mm: float, h_mm: float) -> int:
    return int(math.floor(2 * math.pi * r_mm / (ELEMENTS_PER_WAVELENGTH * h_mm)))


def _refuse_unresolved(harmonics, r_mm: float, n_max: int, parameter: str, mesh: str,
                       elements: str, hint: str = "") -> None:
    """The first harmonic above ``n_max`` (at least 1: n = 0, 1 are beam-like) as an InputError."""
    n_max = max(n_max, 1)
    for n in harmonics:
        if n > n_max:
            raise InputError(
                parameter,
                f"harmonic n = {n} is not resolved by {mesh}: its circumferential wavelength "
                f"2 pi {r_mm:g} mm / {n} = {2 * math.pi * r_mm / n:.3g} mm at the smallest wall "
                f"radius is shorter than {ELEMENTS_PER_WAVELENGTH} {elements}; allowed: n <= {n_max}"
                + hint)


def check_harmonics(harmonics, cfg: GeometryConfig, size_mm: float,
                    parameter: str = "modes.harmonics") -> None:
    """Refuse harmonics n >= 2 beyond :func:`max_resolved_harmonic` (:class:`InputError` naming
    ``parameter``); n = 0 and 1 (axial, torsional, bending: no circumferential wave) always pass."""
    _refuse_unresolved(harmonics, smallest_radius_mm(cfg), max_resolved_harmonic(cfg, size_mm),
                       parameter, "the mesh", f"elements of mesh.size_mm = {size_mm:g} mm",
                       " (or a smaller mesh.size_mm)")


def check_mesh_harmonics(harmonics, nodes, triangles, where: str,
                         parameter: str = "modes.harmonics") -> None:
    """:func:`check_harmonics` for a mesh given as a file (``modes --mesh``): the smallest node
    radius and the median corner-edge length of its triangles stand for the geometry's smallest
    radius and ``mesh.size_mm``."""
    import numpy as np

    corners = np.asarray(triangles)[:, :3]
    p = np.asarray(nodes, dtype=float)
    edges = np.concatenate([np.linalg.norm(p[corners[:, i]] - p[corners[:, (i + 1) % 3]], axis=1)
                            for i in range(3)])
    h_mm, r_mm = 1e3 * float(np.median(edges)), round(1e3 * float(p[:, 0].min()), 6)
    _refuse_unresolved(harmonics, r_mm, _resolved_harmonic(r_mm, h_mm), parameter,
                       f"the mesh {where}", f"of its elements (median edge {h_mm:.3g} mm)")


# ---------------------------------------------------------------------------- the estimate
@dataclass(frozen=True)
class WorkEstimate:
    """Estimated size, peak memory and time of one command (see the module docstring)."""

    command: str
    contour_length_mm: float
    wall_thickness_mm: float
    size_mm: float
    elements: float
    unknowns: float
    solves: int
    memory_gb: float
    time_s: float

    def describe(self) -> str:
        """The estimate in words (used in refusals and in the log)."""
        size = (f"about {self.elements:.2g} triangles and {self.unknowns:.2g} unknowns per harmonic "
                f"(contour {self.contour_length_mm:.4g} mm, wall {self.wall_thickness_mm:g} mm, "
                f"mesh {self.size_mm:g} mm)")
        if self.solves == 0:
            return (f"{size}, about {self.time_s:.3g} s to mesh; one harmonic solved on this "
                    f"mesh needs about {self.memory_gb:.3g} GB")
        return f"{size}, {self.solves} eigen solves: about {self.memory_gb:.3g} GB and {self.time_s:.3g} s"


def _elements(length: float, t: float, h: float, ring_area: float) -> float:
    return 2.6 * (length * t + ring_area) / (h * min(h, t)) + 0.3 * length / h


def _assembly_s(n: float) -> float:
    return 1.2e-5 * n * (n / _N_REF) ** 0.45


def _eigen_s(n: float, k: int) -> float:
    return 0.85 * (n / _N_REF) ** 1.5 * (k + 10) / 22


def _solver_gb(n: float, k: int) -> float:
    lu = 8e-6 * n * (1 + 0.15 * max(0.0, math.log2(n / 2e5)))
    return lu + 8e-9 * n * (2 * k + 2)


def estimate_work(config: Config, harmonics: tuple[int, ...] | None = (), supports: int | None = None,
                  count: int = 0, extra: tuple[str, ...] = (), modes: ModesConfig | None = None,
                  unknowns: float | None = None, label: str = "") -> WorkEstimate:
    """Estimate triangles, unknowns, peak memory and time of some FE work on ``config``'s mesh.

    Parameters
    ----------
    config : Config
    harmonics : tuple of int or None
        Harmonics assembled and solved (None: ``modes.harmonics``; empty: none).
    supports : int, optional
        Eigen solves per harmonic (default: the number of ``modes.supports``).
    count : int
        Modes per solve, at least (``modes.count`` when larger).
    extra : tuple of str
        Other work, from :data:`EXTRA_WORK` (``"mesh"``: meshing the geometry).
    modes : ModesConfig, optional
        The ``[modes]`` section to use (default: ``config.modes``).
    unknowns : float, optional
        Unknowns per harmonic of a given mesh (``modes --mesh FILE``): no meshing is estimated.
    label : str
        What the estimate is of, for messages.

    Returns
    -------
    WorkEstimate
    """
    g, h = config.geometry, config.mesh.size_mm
    modes = config.modes if modes is None else modes
    length = contour_length_mm(g)
    t = g.wall_thickness_mm
    rc = g.stiffening_rings
    ring_area = 0.0
    if rc.enabled and g.cells >= 2:
        ring_area = (g.cells - 1) * max(rc.outer_radius_mm - g.mid_cell.Ri, 0.0) * rc.thickness_mm
    time_s, memory_gb, solves = 0.0, 0.0, 0
    if unknowns is None:
        elements = _elements(length, t, h, ring_area)
        n = 3 * (2 * elements + 2 * length / h)
        if "mesh" in extra:
            time_s, memory_gb = 0.3 + 5e-5 * elements, 0.15 + 1.5e-6 * elements
    else:
        n = float(unknowns)
        elements = n / 6.4
        if "mesh" in extra:
            time_s, memory_gb = 0.5, 0.15
    harmonics = modes.harmonics if harmonics is None else harmonics
    supports = len(modes.supports) if supports is None else supports
    count = max(modes.count, count)
    if harmonics:
        time_s += len(harmonics) * (_assembly_s(n) + supports * _eigen_s(n, count))
        solves = len(harmonics) * supports
        shapes_gb = 8e-9 * n * (count + 2) * len(harmonics) * supports
        memory_gb = max(memory_gb, 0.3 + _solver_gb(n, count) + shapes_gb)
    for kind in extra:
        if kind == "sensitivity":  # 8 re-solves on a mesh 3 times coarser: 1/9 of the unknowns
            time_s += 8 * (_assembly_s(n / 9) * 2 + 4 * _eigen_s(n / 9, modes.count))
            solves += 64
        elif kind == "n = 2 probe":
            time_s += _assembly_s(n) + 4 * _eigen_s(n, modes.count)
            solves += 4
        elif kind == "support ROMs":  # three supports, 40 modes each, 150 for the effective masses
            time_s += _assembly_s(n) + 3 * _eigen_s(n, 40) + _eigen_s(n, 150)
            memory_gb = max(memory_gb, 0.3 + _solver_gb(n, 150))
            solves += 4
        elif kind == "smallest analysis":  # a mesh is made to be solved: one harmonic must fit
            memory_gb = max(memory_gb, 0.3 + _solver_gb(n, modes.count))
        elif kind == "response check":  # 200 direct solves of K - w^2 M
            time_s += 200 * 0.1 * (n / _N_REF) ** 1.3
        elif kind != "mesh":
            raise ValueError(f"unknown kind of work {kind!r} (known: {', '.join(EXTRA_WORK)})")
    return WorkEstimate(label, length, t, h, elements, n, solves, memory_gb, time_s)


def combine(estimates, label: str = "") -> WorkEstimate | None:
    """One estimate of work done one part after another: times and solves add up, the peak
    memory is the largest part's (None: nothing to estimate)."""
    parts = [e for e in estimates if e is not None]
    if not parts:
        return None
    first = parts[0]
    return dataclasses.replace(first, command=label or first.command,
                               solves=sum(e.solves for e in parts),
                               memory_gb=max(e.memory_gb for e in parts),
                               time_s=sum(e.time_s for e in parts),
                               elements=max(e.elements for e in parts),
                               unknowns=max(e.unknowns for e in parts))


# ---------------------------------------------------------------------------- the budget
def available_memory_gb() -> float:
    """Memory available to a new process, GB (``MemAvailable`` of /proc/meminfo, else sysconf)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024 / 1e9
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 1e9
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8.0


def total_memory_gb() -> float:
    """Physical memory of the machine, GB."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 1e9
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8.0


def memory_budget_gb(config: Config) -> float:
    """``limits.memory_gb``; when it is 0, 80 % of :func:`available_memory_gb`, but never below
    :data:`SMALL_JOB_GB` (or half the machine): a small job is not refused because other programs
    hold memory for a moment."""
    given = config.limits.memory_gb
    if given > 0:
        return given
    return max(MEMORY_FRACTION * available_memory_gb(), min(SMALL_JOB_GB, 0.5 * total_memory_gb()))


def time_budget_s(config: Config) -> float:
    """``limits.time_s``, or 3600 s when it is 0."""
    return config.limits.time_s if config.limits.time_s > 0 else DEFAULT_TIME_BUDGET_S


#: keys whose growth drives the estimate, with the advice the message gives
_DRIVERS = {
    "geometry.cells": "fewer cells",
    "mesh.size_mm": "a larger mesh.size_mm",
    "geometry.wall_thickness_mm": "a thinner wall or a larger mesh.size_mm",
    "geometry.beam_pipe_length_mm": "shorter beam pipes",
    "modes.count": "fewer modes",
    "modes.harmonics": "fewer harmonics",
    "modes.supports": "fewer supports",
}


def _driving_key(config: Config, estimate, measure: str) -> str:
    """The key whose value, put back to its default, lowers ``measure`` the most."""
    from .config import default_config

    base = default_config()
    value = getattr(estimate(config), measure)
    best, best_ratio = "mesh.size_mm", 1.0
    for key in _DRIVERS:
        section, name = key.split(".")
        sec = getattr(config, section)
        default = getattr(getattr(base, section), name)
        if getattr(sec, name) == default:
            continue
        try:
            trial = dataclasses.replace(config, **{section: dataclasses.replace(sec, **{name: default})})
            other = getattr(estimate(trial), measure)
        except (InputError, AttributeError):  # the default does not fit with the other keys
            continue
        if other > 0 and value / other > best_ratio * 1.0001:
            best, best_ratio = key, value / other
    return best


def check_budget(config: Config, label: str, estimate) -> WorkEstimate | None:
    """Refuse the work ``estimate(config)`` describes if it exceeds the memory or time budget.

    Parameters
    ----------
    config : Config
    label : str
        What is estimated (the command), for the message.
    estimate : callable
        ``estimate(config) -> list of WorkEstimate or None`` (one per part, combined by
        :func:`combine`); called again on configs with one key put back to its default, to
        name the key that drives the estimate.

    Returns
    -------
    WorkEstimate or None
        When the work fits (None: nothing to estimate).

    Raises
    ------
    InputError
        Naming the key that drives the estimate (the one whose default would shrink it most),
        with the estimate, the budget and how to raise it.
    """
    def total(cfg: Config) -> WorkEstimate:
        return combine(estimate(cfg), label) or WorkEstimate(label, 0, 0, 0, 0, 0, 0, 0.0, 0.0)

    est = combine(estimate(config), label)
    if est is None:
        return None
    mem, tim = memory_budget_gb(config), time_budget_s(config)
    how_mem = (f"limits.memory_gb = {config.limits.memory_gb:g} GB" if config.limits.memory_gb > 0
               else f"80 % of the {available_memory_gb():.3g} GB available, at least "
                    f"{min(SMALL_JOB_GB, 0.5 * total_memory_gb()):.3g} GB")
    if est.memory_gb > mem:
        key = _driving_key(config, total, "memory_gb")
        raise InputError(key, f"`{label}` would need {est.describe()}; over the memory budget "
                              f"of {mem:.3g} GB ({how_mem}); use {_DRIVERS[key]}, or raise the "
                              "budget with --set limits.memory_gb=...")
    if est.time_s > tim:
        key = _driving_key(config, total, "time_s")
        raise InputError(key, f"`{label}` would need {est.describe()}; over the time budget of "
                              f"{tim:.4g} s (limits.time_s); use {_DRIVERS[key]}, or raise the "
                              "budget with --set limits.time_s=...")
    logger.debug("budget: %s", est.describe())  # silent: checks run before any progress
    return est


def check_mode_count(config: Config, modes: ModesConfig | None = None,
                     unknowns: float | None = None) -> None:
    """Refuse ``modes.count`` beyond what the mesh has unknowns for."""
    modes = config.modes if modes is None else modes
    est = estimate_work(config, modes=modes, unknowns=unknowns)
    if modes.count + 2 > est.unknowns / 4:
        raise InputError("modes.count", f"{modes.count} modes per harmonic and support asks for "
                                        f"more than the about {est.unknowns:.2g} unknowns of the "
                                        "mesh can give; ask fewer or use a smaller mesh.size_mm")
