"""Tuning of the cells to a target π-mode frequency and a flat field (``cavityrom rf --tune``).

Two nearly independent knobs, each driven by a secant iteration on the full RF solve:

1. **field flatness** -- the end cells' frequencies (Broyden's method on the two end-cell
   peak ratios, from a finite-difference Jacobian). The geometry stage requires every
   equator joint to share one radius (an end half-cell meets a mid half-cell at the end
   cell's equator), so the end cells cannot have their own ``Req`` without a change of the
   geometry model; their half-cell lengths ``geometry.end_cell_left.L`` and
   ``geometry.end_cell_right.L`` (the standard end-cell tuning knob, as Superfish users do with
   the end-cell length) move the ratio of each end cell's peak |E_z| to the mean of the inner
   cells to 1. Done only when the flatness is below ``min_flatness``, and then up to half-way
   between it and 1 (margin for the Req steps).
2. **frequency** -- the equator radius ``Req`` of all cells (mid cells, and with them the end
   half-cells, which must match) moves the π mode to ``rf.target_frequency_hz``; the first step
   uses the pillbox scaling df/dReq = -f/Req.

Examples
--------
>>> text = config_toml({"rf": {"end_closure": "electric", "modes": 0}, "a": {"b": {"c": [1.0, 2.0]}}})
>>> print(text)
[rf]
end_closure = "electric"
modes = 0
<BLANKLINE>
[a.b]
c = [1.0, 2.0]
<BLANKLINE>
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .._io import write_text
from ..config import Config, GeometryConfig, RFConfig
from ..errors import InputError, SolverError
from ..geometry import build_geometry
from .analysis import check_rf_inputs, iris_planes_m, passband_peaks
from .mesh import mesh_vacuum
from .solve import solve_tm0

__all__ = ["TuningResult", "tune_equator", "config_toml", "write_tuned_config",
           "check_tune_options", "check_tune_target", "check_converged", "DEFAULT_MIN_FLATNESS",
           "MAX_SOLVES", "MAX_REQ_STEP_MM"]

logger = logging.getLogger(__name__)

#: field flatness ``--tune`` reaches unless ``--min-flatness`` says otherwise
DEFAULT_MIN_FLATNESS = 0.95
#: RF solves of one tuning, and the largest change of Req per secant step (mm)
MAX_SOLVES = 16
MAX_REQ_STEP_MM = 2.0
#: the pi mode of an elliptical cell lies above the pillbox TM010 of its equator radius,
#: 2.405 c / (2 pi Req), and (TESLA: 1.17 times) well below twice it: the bounds of the cheap
#: reachability test of :func:`check_tune_target`
_PILLBOX_FACTORS = (1.0, 2.0)


@dataclass(frozen=True)
class TuningResult:
    """Tuned geometry and the π mode it gives.

    ``history``: one dict per RF solve (``req_mm``, ``end_left_L_mm``, ``end_right_L_mm``,
    ``frequency_hz``, ``flatness``).
    """

    geometry: GeometryConfig
    req_mm: float
    end_left_L_mm: float
    end_right_L_mm: float
    pi_mode_frequency_hz: float
    field_flatness: float
    converged: bool
    history: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "req_mm": self.req_mm, "end_left_L_mm": self.end_left_L_mm,
            "end_right_L_mm": self.end_right_L_mm,
            "pi_mode_frequency_hz": self.pi_mode_frequency_hz,
            "field_flatness": self.field_flatness, "converged": self.converged,
            "solves": len(self.history), "history": self.history,
        }


def _with(g: GeometryConfig, req: float, l_left: float, l_right: float) -> GeometryConfig:
    rep = dataclasses.replace
    return rep(g, mid_cell=rep(g.mid_cell, Req=req),
               end_cell_left=rep(g.end_cell_left, Req=req, L=l_left),
               end_cell_right=rep(g.end_cell_right, Req=req, L=l_right))


def _pi_mode(g: GeometryConfig, cfg: RFConfig) -> tuple[float, np.ndarray]:
    """π frequency and |cell peaks| of one geometry (lowest ``cells`` modes only)."""
    geom = build_geometry(g)
    mesh = mesh_vacuum(geom.segments_mm, cfg.mesh_size_mm, cfg.wall_mesh_size_mm)
    modes = solve_tm0(mesh, geom.cells, cfg.end_closure)
    peaks, _, pi = passband_peaks(modes, geom.cells, iris_planes_m(geom))
    return float(modes.frequencies_hz[pi]), np.abs(peaks[pi])


def _end_ratios(p: np.ndarray) -> np.ndarray:
    """Peak of each end cell over the mean of the inner cells (2 cells: left over right)."""
    if p.size == 2:
        return np.array([p[0] / p[1], 1.0])
    inner = p[1:-1].mean()
    return np.array([p[0] / inner, p[-1] / inner])


class TuningInputs(NamedTuple):
    """What the tuning reads of a configuration: its ``rf`` and ``geometry`` sections."""

    rf: RFConfig
    geometry: GeometryConfig


def tune_equator(config: Config | TuningInputs, min_flatness: float = DEFAULT_MIN_FLATNESS,
                 tol_hz: float | None = None, max_solves: int = MAX_SOLVES) -> TuningResult:
    """Tune ``Req`` to ``config.rf.target_frequency_hz`` and the end cells to a flat field.

    Parameters
    ----------
    config : Config or TuningInputs
        Geometry and ``rf`` settings (mesh sizes, end closure, target frequency).
    min_flatness : float
        Field flatness (min/max of the cell peaks of |E_z|) to reach, in (0, 1].
    tol_hz : float, optional
        Accepted |f_π − target|; default 1e-6 of the target (above the discretisation error of
        the default mesh, about 3e-7).
    max_solves : int
        Largest number of RF solves.

    Returns
    -------
    TuningResult
        ``converged`` is False when ``max_solves`` ran out first.
    """
    cfg = config.rf
    g0 = config.geometry
    check_rf_inputs(build_geometry(g0), cfg)
    if not 0 < min_flatness <= 1:
        raise InputError("--min-flatness", f"must lie in (0, 1], got {min_flatness}")
    target = cfg.target_frequency_hz
    tol = 1e-6 * target if tol_hz is None else float(tol_hz)
    x = np.array([g0.mid_cell.Req, g0.end_cell_left.L, g0.end_cell_right.L], dtype=float)
    history: list[dict] = []
    # aim half-way between the minimum and a perfectly flat field, so that the Req steps
    # (which change the flatness a little) do not push it back below the minimum
    goal = 0.5 * (1.0 + min_flatness)

    def evaluate(v: np.ndarray) -> tuple[float, np.ndarray, float]:
        if len(history) >= max_solves:
            raise StopIteration
        f, p = _pi_mode(_with(g0, *v), cfg)
        flat = float(p.min() / p.max())
        history.append({"req_mm": float(v[0]), "end_left_L_mm": float(v[1]),
                        "end_right_L_mm": float(v[2]), "frequency_hz": f, "flatness": flat})
        logger.info("rf tune: Req %.4f mm, L_end %.4f/%.4f mm -> %.6f MHz, flatness %.4f",
                    v[0], v[1], v[2], f / 1e6, flat)
        return f, _end_ratios(p), flat

    try:
        f, rho, flat = evaluate(x)
        slope_f = -f / x[0]                      # pillbox scaling f ∝ 1/Req (Hz/mm)
        sides = [0] if g0.cells == 2 else [0, 1]  # two cells: one ratio (left over right)
        J = None
        while True:
            # 1. end cells: Broyden's method on the end ratios as functions of the end lengths,
            # started from a finite-difference Jacobian (one probe per end)
            while flat < goal:
                if J is None:
                    J = np.zeros((2, 2))
                    for j in sides:
                        probe = x.copy()
                        probe[1 + j] += 0.3
                        _, rho_p, _ = evaluate(probe)
                        J[:, j] = (rho_p - rho) / 0.3
                idx = np.array(sides)
                step = np.zeros(3)
                step[1 + idx] = np.clip(np.linalg.solve(J[np.ix_(idx, idx)], -(rho[idx] - 1.0)),
                                        -1.5, 1.5)
                f, rho_new, flat = evaluate(x + step)
                s_ = step[1:]
                J += np.outer(rho_new - rho - J @ s_, s_) / (s_ @ s_)
                x, rho = x + step, rho_new
            # 2. frequency: secant on Req
            if abs(f - target) <= tol:
                break
            dreq = float(np.clip(-(f - target) / slope_f, -MAX_REQ_STEP_MM, MAX_REQ_STEP_MM))
            x_new = x + np.array([dreq, 0.0, 0.0])
            f_new, rho, flat = evaluate(x_new)
            if f_new != f:
                slope_f = (f_new - f) / dreq
            x, f = x_new, f_new
            if abs(f - target) <= tol and flat >= min_flatness:
                break
        converged = True
    except StopIteration:
        converged = False
        best = min(history, key=lambda h: abs(h["frequency_hz"] - target) + (h["flatness"] < min_flatness) * 1e12)
        x = np.array([best["req_mm"], best["end_left_L_mm"], best["end_right_L_mm"]])
        f, flat = best["frequency_hz"], best["flatness"]
    except InputError as exc:
        raise SolverError(f"tuning left the feasible geometry ({exc}); tune by hand from "
                          f"the last values: {history[-1] if history else x}") from None
    return TuningResult(_with(g0, *x), float(x[0]), float(x[1]), float(x[2]), f, flat,
                        converged, history)


def check_tune_options(tune: bool, min_flatness: Any = None, tuned_config: Any = None) -> float:
    """The options of ``--tune``: refused without ``--tune`` (they would change nothing).

    Parameters
    ----------
    tune : bool
        ``--tune`` was given.
    min_flatness : float, optional
        ``--min-flatness`` as given (None: not given).
    tuned_config : str, optional
        ``--tuned-config`` as given (None: not given).

    Returns
    -------
    float
        The field flatness to reach (:data:`DEFAULT_MIN_FLATNESS` when not given).

    Raises
    ------
    InputError
        Naming the option given without ``--tune``, a flatness outside (0, 1], or a
        ``--tuned-config`` that cannot be written (a folder, or in a place where no file can be
        made: :func:`cavityrom.outdir.check_out_dir` of its folder).

    Examples
    --------
    >>> check_tune_options(True)
    0.95
    >>> check_tune_options(False, tuned_config="my.toml")
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: --tuned-config: has an effect only with --tune (it names the file of the tuned configuration); add --tune or leave it out
    """
    if not tune:
        for option, value, what in (("--min-flatness", min_flatness, "the flatness the tuning reaches"),
                                    ("--tuned-config", tuned_config, "the file of the tuned configuration")):
            if value is not None:
                raise InputError(option, f"has an effect only with --tune (it names {what}); "
                                         "add --tune or leave it out")
    if tuned_config is not None:  # written after the tuning: its folder must take a file now
        from ..outdir import check_out_dir

        path = Path(tuned_config)
        if path.is_dir() or str(tuned_config).strip() == "":
            raise InputError("--tuned-config", f"must name a file, got {str(tuned_config)!r}")
        check_out_dir(path.parent, "--tuned-config")
    if min_flatness is None:
        return DEFAULT_MIN_FLATNESS
    try:
        flat = float(min_flatness)
    except (TypeError, ValueError):
        raise InputError("--min-flatness", f"must be a number in (0, 1], got {min_flatness!r}") from None
    if not 0 < flat <= 1:
        raise InputError("--min-flatness", f"must lie in (0, 1], got {min_flatness}")
    return flat


def check_tune_target(config: Config, max_solves: int = MAX_SOLVES) -> None:
    """Refuse a ``rf.target_frequency_hz`` that ``--tune`` cannot reach, before any RF solve.

    The tuning moves Req by at most :data:`MAX_REQ_STEP_MM` per solve, so by at most
    ``D = MAX_REQ_STEP_MM (max_solves - 1)`` in all. With the π mode between one and two times
    the pillbox TM010 frequency of the equator radius (``2.405 c / (2 pi Req)``), a target below
    the pillbox frequency of ``Req + D`` or above twice that of ``Req - D`` is out of reach.
    Targets inside these (wide) bounds that the tuning still misses end in a
    :class:`~cavityrom.errors.SolverError` (:func:`check_converged`).

    Parameters
    ----------
    config : Config
        Reads ``geometry.mid_cell.Req`` and ``rf.target_frequency_hz``.
    max_solves : int
        RF solves of the tuning.

    Raises
    ------
    InputError
        Naming ``rf.target_frequency_hz``, with the reachable range.

    Examples
    --------
    >>> from cavityrom.config import load_config
    >>> check_tune_target(load_config())
    >>> check_tune_target(load_config(overrides=["rf.target_frequency_hz=1e8"]))
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: rf.target_frequency_hz: 100 MHz is out of reach of --tune: ...
    """
    from .solve import C0, X01

    req = float(config.geometry.mid_cell.Req)
    reach = MAX_REQ_STEP_MM * (max_solves - 1)
    pillbox_hz = lambda r_mm: X01 * C0 / (2 * np.pi * r_mm * 1e-3)  # noqa: E731
    lo = _PILLBOX_FACTORS[0] * pillbox_hz(req + reach)
    hi = _PILLBOX_FACTORS[1] * pillbox_hz(max(req - reach, 1e-3 * req))
    target = float(config.rf.target_frequency_hz)
    if not lo <= target <= hi:
        raise InputError("rf.target_frequency_hz",
                         f"{target / 1e6:g} MHz is out of reach of --tune: it moves the equator "
                         f"radius Req = {req:g} mm by at most {reach:g} mm ({max_solves} RF solves, "
                         f"{MAX_REQ_STEP_MM:g} mm each), which keeps the pi mode between about "
                         f"{lo / 1e6:.4g} and {hi / 1e6:.4g} MHz; scale the cells by hand first "
                         "(geometry.*.Req, A, B, L)")


def check_converged(tuned: TuningResult, target_hz: float,
                    min_flatness: float = DEFAULT_MIN_FLATNESS) -> TuningResult:
    """``tuned`` if the tuning converged, else a :class:`~cavityrom.errors.SolverError` with the
    best point it reached (so no tuned configuration is written that is not tuned).

    Parameters
    ----------
    tuned : TuningResult
        From :func:`tune_equator`.
    target_hz : float
        ``rf.target_frequency_hz`` (named in the message).
    min_flatness : float
        The flatness that was asked for (named in the message).

    Returns
    -------
    TuningResult

    Raises
    ------
    SolverError
        When ``tuned.converged`` is False.
    """
    if tuned.converged:
        return tuned
    raise SolverError(f"--tune did not converge within {len(tuned.history)} RF solves: the best "
                      f"point, Req = {tuned.req_mm:.4f} mm, end L = {tuned.end_left_L_mm:.4f}/"
                      f"{tuned.end_right_L_mm:.4f} mm, gives the pi mode at "
                      f"{tuned.pi_mode_frequency_hz / 1e6:.6f} MHz (target {target_hz / 1e6:.6f} "
                      f"MHz) with flatness "
                      f"{tuned.field_flatness:.3f} (asked: {min_flatness:g}); no tuned "
                      "configuration written; start again from these values")


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def config_toml(data: dict[str, Any], prefix: str = "") -> str:
    """A nested dict of scalars and lists as TOML text (tables for nested dicts)."""
    scalars = {k: v for k, v in data.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    out = []
    if scalars:
        if prefix:
            out.append(f"[{prefix}]")
        out += [f"{k} = {_toml_value(v)}" for k, v in scalars.items()]
        out.append("")
    for k, v in tables.items():
        out.append(config_toml(v, f"{prefix}.{k}" if prefix else k))
    return "\n".join(out)


def write_tuned_config(path: str | Path, config: Config, tuned: TuningResult) -> Path:
    """Write the whole configuration with the tuned geometry as a TOML file ``path``."""
    data = dataclasses.replace(config, geometry=tuned.geometry).to_dict()
    header = (f"# cavityrom configuration tuned by `cavityrom rf --tune`: pi mode "
              f"{tuned.pi_mode_frequency_hz / 1e6:.6f} MHz, field flatness "
              f"{100 * tuned.field_flatness:.2f} %\n")
    return write_text(path, header + config_toml(data))
