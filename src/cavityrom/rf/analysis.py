"""Figures of merit of the accelerating mode and of the TM010 passband.

Formulas (peak field amplitudes; the mode's ω = 2πf, k = ω/c):

- stored energy ``U = (μ0/2) ∫ |H|² dV``;
- accelerating voltage for a particle at the speed of light ``V = |∫ E_z(0, z) exp(ikz) dz|``
  along the whole axis (transit-time corrected);
- ``R/Q = V² / (ωU)`` (linac convention); geometry factor ``G = ω μ0 ∫|H|² dV / ∫|H|² dS``
  (wall only);
- ``Eacc = V / (N λ/2)`` for N cells, λ = c/f; ``Epk``, ``Bpk = μ0 Hpk`` the largest surface
  fields on the wall;
- coupled-cell dispersion relation of a chain of N cells, mode m = 1..N with phase advance
  ``φ_m = mπ/N``: ``f_m = f_{π/2} / sqrt(1 + k cos φ_m)``, i.e. ``1/f_m² = a + b cos φ_m``,
  fitted by least squares; the cell-to-cell coupling is
  ``k_cc = 2 (f_π − f_0) / (f_π + f_0)`` of the fitted curve (φ = 0 and π);
- field flatness ``min / max`` of the cell peaks of |E_z(0, z)| of the π mode.

Examples
--------
>>> from cavityrom.rf.mesh import mesh_vacuum, pillbox_contour
>>> from cavityrom.rf.solve import solve_tm0, ETA0, X01
>>> from cavityrom.rf.fields import ModeField
>>> m = mesh_vacuum(pillbox_contour(100.0, 50.0), 10.0, 5.0)
>>> fom = mode_figures(ModeField.from_modes(solve_tm0(m, 1), 0))
>>> exact_G = ETA0 * X01 / (2 * (1 + 100.0 / 50.0))        # pillbox TM010
>>> bool(abs(fom.geometry_factor_ohm / exact_G - 1) < 1e-6)
True
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass

import numpy as np

from ..config import END_CLOSURES, RFConfig
from ..errors import InputError
from ..geometry.cavity import CavityGeometry
from .fields import AxisField, ModeField, WallFields
from .mesh import mesh_vacuum
from .result import RFResult
from .solve import C0, MU0, X01, solve_tm0, tm0_system

__all__ = ["ModeFigures", "CouplingFit", "mode_figures", "fit_dispersion", "cell_peaks",
           "iris_planes_m", "passband_peaks", "analyse_rf", "pipe_cutoff_hz"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ModeFigures:
    """Integral figures of one TM0 mode (in the field's own amplitude units).

    ``voltage_v`` is the transit-time-corrected on-axis voltage, ``stored_energy_j`` U,
    ``epk_v_per_m`` and ``bpk_t`` the surface peaks and ``epk_z_m``, ``bpk_z_m`` where they sit.
    """

    frequency_hz: float
    stored_energy_j: float
    voltage_v: float
    r_over_q_ohm: float
    geometry_factor_ohm: float
    epk_v_per_m: float
    bpk_t: float
    epk_z_m: float
    bpk_z_m: float


def mode_figures(field: ModeField, wall: WallFields | None = None,
                 axis: AxisField | None = None) -> ModeFigures:
    """R/Q, G, V, U and the surface peaks of one mode (formulas in the module docstring).

    Parameters
    ----------
    field : ModeField
    wall, axis : optional
        Precomputed :meth:`ModeField.wall_fields` / :meth:`ModeField.axis_field`.

    Returns
    -------
    ModeFigures
    """
    wall = field.wall_fields() if wall is None else wall
    axis = field.axis_field() if axis is None else axis
    omega = field.omega
    h2v = field.volume_h2()
    U = 0.5 * MU0 * h2v
    V = float(abs(np.sum(axis.Ez * np.exp(1j * omega / C0 * axis.z) * axis.dz)))
    ie, ih = int(np.argmax(wall.E)), int(np.argmax(wall.H))
    return ModeFigures(
        frequency_hz=field.frequency_hz,
        stored_energy_j=float(U),
        voltage_v=V,
        r_over_q_ohm=float(V**2 / (omega * U)),
        geometry_factor_ohm=float(omega * MU0 * h2v / field.wall_h2()),
        epk_v_per_m=float(wall.E[ie]),
        bpk_t=float(MU0 * wall.H[ih]),
        epk_z_m=float(wall.z[ie]),
        bpk_z_m=float(wall.z[ih]),
    )


@dataclass(frozen=True)
class CouplingFit:
    """Least-squares fit of ``1/f_m² = a + b cos(mπ/N)`` to the passband.

    ``k_model = b/a`` (the coupling constant of the chain model), ``f0_hz`` and ``fpi_hz`` the
    fitted curve at φ = 0 and π, ``cell_coupling = 2 (fpi − f0) / (fpi + f0)``,
    ``rms_relative_residual`` of the fitted frequencies.
    """

    k_model: float
    f_pi_half_hz: float
    f0_hz: float
    fpi_hz: float
    cell_coupling: float
    rms_relative_residual: float


def fit_dispersion(passband_hz: np.ndarray) -> CouplingFit | None:
    """Fit the coupled-cell dispersion relation to the N passband modes (ascending).

    Returns None for a single cell (no coupling).
    """
    f = np.asarray(passband_hz, dtype=float)
    n = f.size
    if n < 2:
        return None
    phi = np.arange(1, n + 1) * np.pi / n
    A = np.column_stack([np.ones(n), np.cos(phi)])
    (a, b), *_ = np.linalg.lstsq(A, 1.0 / f**2, rcond=None)
    fit = 1.0 / np.sqrt(A @ np.array([a, b]))
    f0, fpi = 1.0 / np.sqrt(a + b), 1.0 / np.sqrt(a - b)
    return CouplingFit(
        k_model=float(b / a), f_pi_half_hz=float(1 / np.sqrt(a)), f0_hz=float(f0),
        fpi_hz=float(fpi), cell_coupling=float(2 * (fpi - f0) / (fpi + f0)),
        rms_relative_residual=float(np.sqrt(np.mean((fit / f - 1) ** 2))),
    )


def iris_planes_m(geom: CavityGeometry) -> np.ndarray:
    """z of the N + 1 iris planes (cell boundaries), left to right, m."""
    cfg = geom.config
    n = cfg.cells
    lengths = [cfg.end_cell_left.L] + [cfg.mid_cell.L] * (2 * n - 2) + [cfg.end_cell_right.L]
    z = cfg.beam_pipe_length_mm[0] + np.concatenate([[0.0], np.cumsum(lengths)])
    return z[::2] * 1e-3


def cell_peaks(axis: AxisField, irises_m: np.ndarray) -> np.ndarray:
    """Signed E_z(0, z) at the largest |E_z| within each cell (between neighbouring irises)."""
    out = []
    for z0, z1 in zip(irises_m[:-1], irises_m[1:]):
        sel = np.flatnonzero((axis.z >= z0) & (axis.z <= z1))
        out.append(axis.Ez[sel[np.argmax(np.abs(axis.Ez[sel]))]])
    return np.array(out)


def pipe_cutoff_hz(radius_m: float) -> float:
    """TM01 cut-off of a circular pipe, ``2.405 c / (2π R)``."""
    return X01 * C0 / (2 * np.pi * radius_m)


def passband_peaks(modes, n: int, irises_m: np.ndarray) -> tuple[list, np.ndarray, int]:
    """Cell peaks of E_z(0, z) of the n lowest modes, their sign changes, and the π mode.

    The π mode is the highest passband mode whose cell peaks alternate in sign (n − 1 sign
    changes); if none does, the highest mode (with a warning).
    """
    peaks, changes = [], []
    for m in range(n):
        p = cell_peaks(ModeField.from_modes(modes, m).axis_field(), irises_m)
        peaks.append(p)
        changes.append(int(np.count_nonzero(np.sign(p[1:]) != np.sign(p[:-1]))))
    changes = np.array(changes)
    alternating = np.flatnonzero(changes == n - 1)
    if not alternating.size:
        logger.warning("rf: no passband mode alternates in sign from cell to cell; taking the "
                       "highest as the pi mode")
    return peaks, changes, int(alternating[-1]) if alternating.size else n - 1


def check_rf_inputs(geom: CavityGeometry, cfg: RFConfig) -> int:
    """Refuse rf settings and geometries the rf stage cannot solve (before any mesh); return the
    number of TM0 modes to solve."""
    cfg.validate("rf")
    if geom.cells < 1:
        raise InputError("geometry.cells", "the rf stage needs a cavity (cells >= 1): a plain tube "
                         "holds no TM010 mode below the cut-off of its pipe")
    count = cfg.modes or geom.cells
    if count < geom.cells:
        raise InputError("rf.modes", f"must be 0 or >= geometry.cells = {geom.cells} (the TM010 "
                         f"passband has one mode per cell and the pi mode is its highest), got {cfg.modes}")
    return count


def analyse_rf(geom: CavityGeometry, cfg: RFConfig) -> RFResult:
    """Mesh, solve and analyse the TM0 modes of the cavity's inner contour.

    Parameters
    ----------
    geom : CavityGeometry
        From :func:`cavityrom.geometry.build_geometry`; its ``segments_mm`` are meshed.
    cfg : RFConfig
        Mesh sizes, end closure, number of modes.

    Returns
    -------
    RFResult
        Passband, π mode (scaled to Eacc = 1 MV/m), coupling fit, flatness, figures of merit,
        and the π frequency under both end closures.

    Raises
    ------
    InputError
        ``geometry.cells`` < 1, bad ``rf`` values, or the contour holds no TM010 passband below
        the TM01 cut-off of the beam pipe (``geometry.beam_pipe_radius_mm``).
    """
    count = check_rf_inputs(geom, cfg)
    n = geom.cells
    t = {}
    t0 = time.perf_counter()
    mesh = mesh_vacuum(geom.segments_mm, cfg.mesh_size_mm, cfg.wall_mesh_size_mm)
    t["mesh"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    system = tm0_system(mesh)
    t["assembly"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    modes = solve_tm0(system, count, cfg.end_closure)
    passband = modes.frequencies_hz[:n]
    t["solve"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the other closure: the mode nearest the π mode (a few ppm away when the pipes are long)
    other = next(c for c in END_CLOSURES if c != cfg.end_closure)
    alt = solve_tm0(system, 2, other, shift_hz=float(passband.max()))
    t["solve_other_closure"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cutoff = pipe_cutoff_hz(geom.config.beam_pipe_radius_mm * 1e-3)
    f_alt = float(alt.frequencies_hz[np.argmin(np.abs(alt.frequencies_hz - passband.max()))])
    worst = max(float(passband.max()), f_alt)
    if worst >= cutoff:
        raise InputError(
            "geometry.beam_pipe_radius_mm",
            f"the contour holds no TM010 passband below the TM01 cut-off of the beam pipe "
            f"(2.405 c / (2 pi R) = {cutoff / 1e9:.4g} GHz for R = {geom.config.beam_pipe_radius_mm:g} mm): "
            f"TM0 mode {n} (the top of the passband) is at {worst / 1e9:.4g} GHz, not trapped in the cells; "
            "make the cells larger than the pipe (Req) or the pipe narrower")
    irises = iris_planes_m(geom)
    peaks, changes, pi = passband_peaks(modes, n, irises)
    field = ModeField.from_modes(modes, pi)
    wall, axis = field.wall_fields(geom.segments_mm), field.axis_field()
    fom = mode_figures(field, wall, axis)
    lam = C0 / fom.frequency_hz
    eacc = fom.voltage_v / (n * lam / 2)
    cp = np.abs(peaks[pi])
    # H scaled to Eacc = 1 MV/m, sign such that the largest cell peak of E_z is positive
    scale = float(np.sign(peaks[pi][np.argmax(cp)])) * 1e6 / eacc
    field = ModeField.from_modes(modes, pi, scale=scale)
    wall = wall._replace(E=wall.E * abs(scale), H=wall.H * abs(scale))
    axis = axis._replace(Ez=axis.Ez * scale)
    fom = mode_figures(field, wall, axis)
    t["post"] = time.perf_counter() - t0
    logger.info("rf: pi mode %.6f MHz, R/Q %.1f Ohm, G %.1f Ohm, flatness %.3f",
                fom.frequency_hz / 1e6, fom.r_over_q_ohm, fom.geometry_factor_ohm, cp.min() / cp.max())
    coupling = fit_dispersion(passband)
    n_lam = n * lam / 2
    # the same voltage integrated from the first to the last iris plane only (no pipe fringes)
    inside = (axis.z >= irises[0]) & (axis.z <= irises[-1])
    v_active = abs(np.sum((axis.Ez * np.exp(1j * field.omega / C0 * axis.z) * axis.dz)[inside]))
    rq_active = float(v_active**2 / (field.omega * fom.stored_energy_j))
    return RFResult(
        pi_mode_frequency_hz=fom.frequency_hz,
        passband_hz=passband,
        cell_coupling=None if coupling is None else coupling.cell_coupling,
        field_flatness=float(cp.min() / cp.max()),
        r_over_q_ohm=fom.r_over_q_ohm,
        r_over_q_iris_to_iris_ohm=rq_active,
        geometry_factor_ohm=fom.geometry_factor_ohm,
        epk_over_eacc=fom.epk_v_per_m / 1e6,
        bpk_over_eacc_mt_per_mv_m=fom.bpk_t * 1e3,
        active_length_m=float(n_lam),
        end_closure=cfg.end_closure,
        cells=n,
        pi_mode_index=pi,
        higher_modes_hz=modes.frequencies_hz[n:],
        pi_by_closure_hz={cfg.end_closure: fom.frequency_hz, other: f_alt},
        coupling_fit=None if coupling is None else dataclasses.asdict(coupling),
        cell_peaks=peaks[pi] / peaks[pi][np.argmax(cp)],
        sign_changes=changes,
        stored_energy_j_at_1mv_m=fom.stored_energy_j,
        voltage_v_at_1mv_m=fom.voltage_v,
        epk_z_m=fom.epk_z_m,
        bpk_z_m=fom.bpk_z_m,
        pipe_cutoff_hz=cutoff,
        iris_planes_m=irises,
        target_frequency_hz=cfg.target_frequency_hz,
        loaded_q=cfg.loaded_q,
        geometric_active_length_m=geom.active_length_mm * 1e-3,
        mesh={"size_mm": cfg.mesh_size_mm, "wall_size_mm": cfg.wall_mesh_size_mm,
              "nodes": mesh.n_nodes, "elements": mesh.n_elements, "dofs": int(modes.basis.N)},
        field=field, axis=axis, wall=wall, timings_s=t,
    )
