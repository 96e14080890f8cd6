"""The rf stage's result: numbers (``rf.json``, schema ``cavityrom.rf/1``) and fields (``fields.npz``).

``rf.json`` holds the keys of issue 12 -- ``pi_mode_frequency_hz``, ``passband_hz``,
``cell_coupling``, ``field_flatness``, ``r_over_q_ohm``, ``geometry_factor_ohm``,
``epk_over_eacc``, ``bpk_over_eacc_mt_per_mv_m``, ``active_length_m``, ``end_closure`` -- and
more (see :meth:`RFResult.to_dict`). ``cell_coupling`` is null for a single cell (no passband).
All fields are scaled to Eacc = 1 MV/m; the stored energy at another Eacc scales with Eacc².

``fields.npz`` (:meth:`ModeField.save`) holds the vacuum mesh, H_phi of the π mode at its nodes
(A/m at Eacc = 1 MV/m) and the on-axis and wall profiles; ``fields.vtu`` the same for ParaView.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import NPZ_ERRORS, read_json, write_json
from ..errors import InputError
from .fields import AxisField, ModeField, WallFields

__all__ = ["RFResult", "SCHEMA", "check_rf_record", "check_rf_arrays"]

SCHEMA = "cavityrom.rf/1"
_MV = 1e6


#: keys of ``rf.json`` that hold a positive finite number
_POSITIVE = ("pi_mode_frequency_hz", "r_over_q_ohm", "r_over_q_iris_to_iris_ohm",
             "geometry_factor_ohm", "epk_over_eacc", "bpk_over_eacc_mt_per_mv_m", "active_length_m",
             "stored_energy_j_at_1mv_m", "voltage_v_at_1mv_m", "pipe_cutoff_hz",
             "target_frequency_hz", "loaded_q", "geometric_active_length_m")
#: keys of ``rf.json`` that hold a finite number of either sign
_FINITE = ("epk_z_m", "bpk_z_m")
#: list keys and their length in cells (None: any length)
_LISTS = {"passband_hz": 0, "cell_peaks": 0, "passband_sign_changes": 0, "iris_planes_m": 1,
          "higher_modes_hz": None}
#: the other keys :meth:`RFResult.load` reads
_OTHER = ("cell_coupling", "field_flatness", "end_closure", "cells", "pi_mode_index",
          "pi_mode_frequency_by_closure_hz", "coupling_fit", "mesh")
#: ``rf.json`` and ``fields.npz`` agree on the pi frequency to this relative difference
_SAME_FREQUENCY = 1e-9


def _real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_rf_record(d: Any, where: str) -> None:
    """Refuse an ``rf.json`` content that :meth:`RFResult.load` could not turn into a result.

    Parameters
    ----------
    d : object
        The parsed ``rf.json``.
    where : str
        The file, named in a refusal.

    Raises
    ------
    InputError
        Naming ``where`` and the key: the schema, a missing key, a number that is not finite
        (or not positive where it must be), a list of the wrong length for ``cells``, a
        ``pi_mode_index`` outside the passband, an unknown ``end_closure``.

    Examples
    --------
    >>> check_rf_record({"schema": SCHEMA}, "rf.json")
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: rf.json: lacks the key 'pi_mode_frequency_hz'; not a complete rf stage file
    """
    from ..config import END_CLOSURES

    if not isinstance(d, dict) or d.get("schema") != SCHEMA:
        raise InputError(where, f"is not a {SCHEMA} file")
    for key in (*_POSITIVE, *_FINITE, *_LISTS, *_OTHER):
        if key not in d:
            raise InputError(where, f"lacks the key {key!r}; not a complete rf stage file")
    for key in _POSITIVE:
        if not _real(d[key]) or d[key] <= 0:
            raise InputError(f"{where}: {key}", f"must be a finite number > 0, got {d[key]!r}")
    for key in _FINITE:
        if not _real(d[key]):
            raise InputError(f"{where}: {key}", f"must be a finite number, got {d[key]!r}")
    cells = d["cells"]
    if isinstance(cells, bool) or not isinstance(cells, int) or cells < 1:
        raise InputError(f"{where}: cells", f"must be an integer >= 1, got {cells!r}")
    for key, extra in _LISTS.items():
        v = d[key]
        if not isinstance(v, list) or not all(_real(x) for x in v):
            raise InputError(f"{where}: {key}", "must be a list of finite numbers")
        if extra is not None and len(v) != cells + extra:
            raise InputError(f"{where}: {key}", f"has {len(v)} values, expected {cells + extra} "
                                                f"for {cells} cells")
    if any(f <= 0 for f in d["passband_hz"] + d["higher_modes_hz"]):
        raise InputError(f"{where}: passband_hz", "frequencies must be > 0 Hz")
    pi = d["pi_mode_index"]
    if isinstance(pi, bool) or not isinstance(pi, int) or not 0 <= pi < cells:
        raise InputError(f"{where}: pi_mode_index", f"must be an integer in [0, {cells - 1}], got {pi!r}")
    if not _real(d["field_flatness"]) or not 0 < d["field_flatness"] <= 1:
        raise InputError(f"{where}: field_flatness", f"must lie in (0, 1], got {d['field_flatness']!r}")
    if d["end_closure"] not in END_CLOSURES:
        raise InputError(f"{where}: end_closure", f"must be one of {', '.join(END_CLOSURES)}, "
                                                  f"got {d['end_closure']!r}")
    by = d["pi_mode_frequency_by_closure_hz"]
    if not isinstance(by, dict) or set(by) != set(END_CLOSURES) \
            or not all(_real(f) and f > 0 for f in by.values()):
        raise InputError(f"{where}: pi_mode_frequency_by_closure_hz",
                         f"must give a frequency > 0 Hz for each of {', '.join(END_CLOSURES)}")
    if d["cell_coupling"] is not None and not _real(d["cell_coupling"]):
        raise InputError(f"{where}: cell_coupling", "must be a finite number or null")
    if not isinstance(d["mesh"], dict):
        raise InputError(f"{where}: mesh", "must be a table of the mesh facts")


def check_rf_arrays(field: Any, axis: Any, wall: Any, frequency_hz: float, where: str) -> None:
    """Refuse ``fields.npz`` arrays that do not fit together or do not belong to ``rf.json``.

    Parameters
    ----------
    field : ModeField
        The π mode on its mesh.
    axis, wall : AxisField, WallFields
        The on-axis and wall profiles.
    frequency_hz : float
        ``pi_mode_frequency_hz`` of ``rf.json``.
    where : str
        The file, named in a refusal.

    Raises
    ------
    InputError
        Naming ``where``: H_phi not one finite value per node, an element index outside the
        nodes, profiles of unequal lengths or non-finite values, another π frequency.
    """
    nodes, tri = np.asarray(field.mesh.nodes), np.asarray(field.mesh.triangles)
    h = np.asarray(field.H_nodes)
    if nodes.ndim != 2 or nodes.shape[1] != 2 or not np.all(np.isfinite(nodes)):
        raise InputError(where, "nodes_m must be finite (n, 2) coordinates")
    if h.shape != (nodes.shape[0],) or not np.all(np.isfinite(h)):
        raise InputError(where, f"H_phi_a_per_m must hold one finite value per node ({nodes.shape[0]}), "
                                f"has shape {h.shape}")
    if tri.ndim != 2 or tri.shape[1] != 6 or tri.size == 0 or tri.min() < 0 or tri.max() >= nodes.shape[0]:
        raise InputError(where, "triangles must be triangle6 node indices within the nodes")
    for name, part in (("axis", axis), ("wall", wall)):
        arrays = [np.asarray(a) for a in part]
        if len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 1 \
                or not all(np.all(np.isfinite(a)) for a in arrays):
            raise InputError(where, f"the {name} profile arrays must be finite and of one length")
    if not abs(field.frequency_hz - frequency_hz) <= _SAME_FREQUENCY * frequency_hz:
        raise InputError(where, f"holds a mode at {field.frequency_hz:.9g} Hz, but rf.json a pi mode "
                                f"at {frequency_hz:.9g} Hz: the files come from different runs")


@dataclass
class RFResult:
    """Accelerating (π) mode and TM010 passband of a cavity; fields at Eacc = 1 MV/m.

    Attributes
    ----------
    pi_mode_frequency_hz : float
        π mode with the chosen ``end_closure``.
    passband_hz : (N,) array
        The N TM010 modes, ascending (mode m has phase advance mπ/N).
    cell_coupling : float or None
        ``2 (f_π − f_0)/(f_π + f_0)`` of the fitted dispersion curve (None for one cell).
    field_flatness : float
        min/max of the cell peaks of |E_z(0, z)| of the π mode.
    r_over_q_ohm, geometry_factor_ohm : float
        ``V²/(ωU)`` (linac convention, V along the whole axis) and ``ω μ0 ∫|H|²dV / ∫|H|²dS``.
    r_over_q_iris_to_iris_ohm : float
        The same with V integrated from the first to the last iris plane only.
    epk_over_eacc : float
    bpk_over_eacc_mt_per_mv_m : float
    active_length_m : float
        ``N λ/2``, the length in ``Eacc = V / (N λ/2)``.
    end_closure : str
    cells : int
    pi_mode_index : int
        Index of the π mode in ``passband_hz`` (the mode whose cell peaks alternate in sign).
    higher_modes_hz : array
        Modes above the passband that were computed too (``rf.modes`` > cells).
    pi_by_closure_hz : dict
        π-mode frequency with each end closure (``electric``, ``magnetic``).
    coupling_fit : dict or None
        ``k_model``, ``f_pi_half_hz``, ``f0_hz``, ``fpi_hz``, ``rms_relative_residual``.
    cell_peaks : (N,) array
        Signed cell peaks of E_z(0, z) of the π mode over the largest one.
    sign_changes : (N,) array
        Sign changes between neighbouring cell peaks of each passband mode (m − 1 for mode m).
    stored_energy_j_at_1mv_m, voltage_v_at_1mv_m : float
    epk_z_m, bpk_z_m : float
        Where the surface peaks sit.
    pipe_cutoff_hz : float
        TM01 cut-off of the beam pipe.
    iris_planes_m : (N + 1,) array
        Cell boundaries on the axis.
    target_frequency_hz, loaded_q : float
        From the config (``loaded_q``: the assumed loaded Q, for the detuning stage).
    geometric_active_length_m : float
        Iris-to-iris length of the cells from the geometry.
    mesh : dict
        ``size_mm``, ``wall_size_mm``, ``nodes``, ``elements``, ``dofs``.
    timings_s : dict
    field : ModeField
        π mode on its mesh (H_phi in A/m at Eacc = 1 MV/m).
    axis : AxisField
        E_z(0, z) in V/m at Eacc = 1 MV/m.
    wall : WallFields
        |E|, |H| along the wall at Eacc = 1 MV/m.
    tuning : TuningResult or None
        The equator and end-cell tuning behind this geometry (``cavityrom rf --tune``).
    """

    pi_mode_frequency_hz: float
    passband_hz: np.ndarray
    cell_coupling: float | None
    field_flatness: float
    r_over_q_ohm: float
    r_over_q_iris_to_iris_ohm: float
    geometry_factor_ohm: float
    epk_over_eacc: float
    bpk_over_eacc_mt_per_mv_m: float
    active_length_m: float
    end_closure: str
    cells: int
    pi_mode_index: int
    higher_modes_hz: np.ndarray
    pi_by_closure_hz: dict
    coupling_fit: dict | None
    cell_peaks: np.ndarray
    sign_changes: np.ndarray
    stored_energy_j_at_1mv_m: float
    voltage_v_at_1mv_m: float
    epk_z_m: float
    bpk_z_m: float
    pipe_cutoff_hz: float
    iris_planes_m: np.ndarray
    target_frequency_hz: float
    loaded_q: float
    geometric_active_length_m: float
    mesh: dict
    field: ModeField = dataclasses.field(repr=False)
    axis: AxisField = dataclasses.field(repr=False)
    wall: WallFields = dataclasses.field(repr=False)
    timings_s: dict = dataclasses.field(default_factory=dict)
    tuning: Any = dataclasses.field(default=None, repr=False)

    # ------------------------------------------------------------------ derived
    def stored_energy_j(self, eacc_mv_per_m: float) -> float:
        """Stored energy U at the accelerating gradient ``eacc_mv_per_m`` (J); U ∝ Eacc²."""
        return self.stored_energy_j_at_1mv_m * float(eacc_mv_per_m) ** 2

    @property
    def closure_shift_hz(self) -> float:
        """π frequency with a magnetic minus with an electric end closure (Hz)."""
        return self.pi_by_closure_hz["magnetic"] - self.pi_by_closure_hz["electric"]

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """The ``rf.json`` content (strict JSON: None for a missing coupling)."""
        return {
            "schema": SCHEMA,
            "pi_mode_frequency_hz": self.pi_mode_frequency_hz,
            "passband_hz": self.passband_hz,
            "cell_coupling": self.cell_coupling,
            "field_flatness": self.field_flatness,
            "r_over_q_ohm": self.r_over_q_ohm,
            "r_over_q_iris_to_iris_ohm": self.r_over_q_iris_to_iris_ohm,
            "geometry_factor_ohm": self.geometry_factor_ohm,
            "epk_over_eacc": self.epk_over_eacc,
            "bpk_over_eacc_mt_per_mv_m": self.bpk_over_eacc_mt_per_mv_m,
            "active_length_m": self.active_length_m,
            "end_closure": self.end_closure,
            "cells": self.cells,
            "pi_mode_index": self.pi_mode_index,
            "higher_modes_hz": self.higher_modes_hz,
            "pi_mode_frequency_by_closure_hz": self.pi_by_closure_hz,
            "closure_shift_hz": self.closure_shift_hz,
            "coupling_fit": self.coupling_fit,
            "cell_peaks": self.cell_peaks,
            "passband_sign_changes": self.sign_changes,
            "stored_energy_j_at_1mv_m": self.stored_energy_j_at_1mv_m,
            "voltage_v_at_1mv_m": self.voltage_v_at_1mv_m,
            "epk_z_m": self.epk_z_m,
            "bpk_z_m": self.bpk_z_m,
            "pipe_cutoff_hz": self.pipe_cutoff_hz,
            "iris_planes_m": self.iris_planes_m,
            "target_frequency_hz": self.target_frequency_hz,
            "loaded_q": self.loaded_q,
            "geometric_active_length_m": self.geometric_active_length_m,
            "mesh": self.mesh,
            "timings_s": self.timings_s,
        }

    def save(self, folder: str | Path) -> Path:
        """Write ``rf.json``, ``fields.npz`` and ``fields.vtu`` into ``folder``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        self.field.save(folder / "fields.npz", **{f"axis_{k}": v for k, v in self.axis._asdict().items()},
                        **{f"wall_{k}": v for k, v in self.wall._asdict().items()})
        self.field.save_vtu(folder / "fields.vtu")
        return write_json(folder / "rf.json", self.to_dict())

    @classmethod
    def load(cls, folder: str | Path) -> "RFResult":
        """Read a folder written by :meth:`save`, checked (:func:`check_rf_record`,
        :func:`check_rf_arrays`): a damaged or incomplete folder is an :class:`InputError`
        naming the file."""
        folder = Path(folder)
        d = read_json(folder / "rf.json")
        check_rf_record(d, str(folder / "rf.json"))
        fld = ModeField.load(folder / "fields.npz")
        try:
            with np.load(folder / "fields.npz", allow_pickle=False) as z:
                axis = AxisField(*(z[f"axis_{k}"] for k in AxisField._fields))
                wall = WallFields(*(z[f"wall_{k}"] for k in WallFields._fields))
        except NPZ_ERRORS as exc:
            raise InputError(str(folder / "fields.npz"), f"cannot be read: {exc}") from None
        check_rf_arrays(fld, axis, wall, d["pi_mode_frequency_hz"], str(folder / "fields.npz"))
        arr = np.asarray
        return cls(
            pi_mode_frequency_hz=d["pi_mode_frequency_hz"], passband_hz=arr(d["passband_hz"]),
            cell_coupling=d["cell_coupling"], field_flatness=d["field_flatness"],
            r_over_q_ohm=d["r_over_q_ohm"], r_over_q_iris_to_iris_ohm=d["r_over_q_iris_to_iris_ohm"],
            geometry_factor_ohm=d["geometry_factor_ohm"],
            epk_over_eacc=d["epk_over_eacc"], bpk_over_eacc_mt_per_mv_m=d["bpk_over_eacc_mt_per_mv_m"],
            active_length_m=d["active_length_m"], end_closure=d["end_closure"], cells=d["cells"],
            pi_mode_index=d["pi_mode_index"], higher_modes_hz=arr(d["higher_modes_hz"]),
            pi_by_closure_hz=d["pi_mode_frequency_by_closure_hz"], coupling_fit=d["coupling_fit"],
            cell_peaks=arr(d["cell_peaks"]), sign_changes=arr(d["passband_sign_changes"]),
            stored_energy_j_at_1mv_m=d["stored_energy_j_at_1mv_m"],
            voltage_v_at_1mv_m=d["voltage_v_at_1mv_m"], epk_z_m=d["epk_z_m"], bpk_z_m=d["bpk_z_m"],
            pipe_cutoff_hz=d["pipe_cutoff_hz"], iris_planes_m=arr(d["iris_planes_m"]),
            target_frequency_hz=d["target_frequency_hz"], loaded_q=d["loaded_q"],
            geometric_active_length_m=d["geometric_active_length_m"], mesh=d["mesh"],
            field=fld, axis=axis, wall=wall, timings_s=d.get("timings_s", {}),
        )
