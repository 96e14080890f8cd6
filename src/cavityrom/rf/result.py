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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import read_json, write_json
from ..errors import InputError
from .fields import AxisField, ModeField, WallFields

__all__ = ["RFResult", "SCHEMA"]

SCHEMA = "cavityrom.rf/1"
_MV = 1e6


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
        """Read a folder written by :meth:`save`."""
        folder = Path(folder)
        d = read_json(folder / "rf.json")
        if d.get("schema") != SCHEMA:
            raise InputError(str(folder / "rf.json"), f"is not a {SCHEMA} file")
        fld = ModeField.load(folder / "fields.npz")
        with np.load(folder / "fields.npz", allow_pickle=False) as z:
            axis = AxisField(*(z[f"axis_{k}"] for k in AxisField._fields))
            wall = WallFields(*(z[f"wall_{k}"] for k in WallFields._fields))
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
