"""Checks of the rf stage that can fail before any work: the vacuum mesh's size, the options of
``--tune`` and its target (issue 20).

Each check reads the configuration (and the command's options as a plain mapping) and raises
:class:`~cavityrom.errors.InputError` naming the key or option; none meshes or solves.

Examples
--------
>>> from cavityrom.config import load_config
>>> check_rf_mesh(load_config()) < 30000
True
>>> check_rf_mesh(load_config(overrides=["rf.mesh_size_mm=0.3", "rf.wall_mesh_size_mm=0.3"]))
Traceback (most recent call last):
...
cavityrom.errors.InputError: rf.mesh_size_mm: 0.3 mm (wall 0.3 mm) would give about ...
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

from .mesh import check_vacuum_mesh
from .tuning import check_tune_options, check_tune_target

__all__ = ["check_rf_mesh", "check_options", "check_rf_folder", "check_same_contour",
           "SAME_CONTOUR_M"]

#: iris planes and the extent of the vacuum mesh agree with the geometry's within this (m)
SAME_CONTOUR_M = 1e-6


def check_rf_mesh(config: Any) -> float:
    """Refuse ``rf.mesh_size_mm`` / ``rf.wall_mesh_size_mm`` whose vacuum mesh of the
    configured geometry would exceed :data:`cavityrom.rf.mesh.MAX_VACUUM_ELEMENTS` triangles
    (:func:`cavityrom.rf.mesh.check_vacuum_mesh`; the geometry is built, not meshed).

    Parameters
    ----------
    config : Config
        Reads ``geometry`` and ``rf``.

    Returns
    -------
    float
        The estimated triangle count.

    Raises
    ------
    InputError
        Naming the rf mesh key, or a geometry key of an infeasible geometry.
    """
    from ..geometry import build_geometry

    config.rf.validate("rf")
    geom = build_geometry(config.geometry)
    return check_vacuum_mesh(geom.segments_mm, config.rf.mesh_size_mm, config.rf.wall_mesh_size_mm)


def check_options(config: Any, options: Mapping[str, Any]) -> None:
    """Every check of ``cavityrom rf`` before work: the vacuum mesh, ``--tune`` options given
    without ``--tune``, ``--min-flatness`` and a target out of the tuning's reach.

    Parameters
    ----------
    config : Config
    options : mapping
        ``tune``, ``min_flatness``, ``tuned_config`` (as parsed; None when not given).

    Raises
    ------
    InputError
        The first failed check.
    """
    tune = bool(options.get("tune"))
    check_tune_options(tune, options.get("min_flatness"), options.get("tuned_config"))
    check_rf_mesh(config)
    if tune:
        check_tune_target(config)


def check_same_contour(rf: Any, geom: Any, where: str) -> None:
    """Refuse an rf result of another inner contour than the geometry ``geom``.

    The rf stage reads only the inner contour, so the cell count, the iris planes and the
    vacuum mesh's extent (the equator radius and the two pipe ends) must agree with ``geom``
    to :data:`SAME_CONTOUR_M`.

    Parameters
    ----------
    rf : RFResult
    geom : CavityGeometry
        The geometry the other stages use (the config's, or that of a ``--modes`` folder).
    where : str
        The rf folder (``--rf DIR``), named in a refusal.

    Raises
    ------
    InputError
        Naming ``where`` and what differs.
    """
    from .analysis import iris_planes_m

    if rf.cells != geom.cells:
        raise InputError(where, f"holds the rf stage of a {rf.cells}-cell cavity, not of this "
                                f"{geom.cells}-cell geometry; run `cavityrom rf` with this config")
    pts = np.vstack([s.sample(9) for s in geom.segments_mm]) * 1e-3
    nodes = np.asarray(rf.field.mesh.nodes)
    checks = (("the iris planes", np.asarray(rf.iris_planes_m), iris_planes_m(geom)),
              ("the equator radius", nodes[:, 0].max(), pts[:, 0].max()),
              ("the pipe ends", np.array([nodes[:, 1].min(), nodes[:, 1].max()]),
               np.array([pts[:, 1].min(), pts[:, 1].max()])))
    for what, got, want in checks:
        diff = float(np.max(np.abs(np.asarray(got) - np.asarray(want))))
        if not diff <= SAME_CONTOUR_M:
            raise InputError(where, f"holds the rf stage of another geometry: {what} differ by "
                                    f"{diff * 1e3:.4g} mm from this config's; run `cavityrom rf` "
                                    "with this config")


def check_rf_folder(folder: Any, geom: Any, parameter: str = "--rf") -> Any:
    """The rf result in ``folder`` (``--rf DIR``), read and checked, of the geometry ``geom``.

    Parameters
    ----------
    folder : str or Path
        A folder written by ``cavityrom rf`` (``rf.json``, ``fields.npz``).
    geom : CavityGeometry
        The geometry the result must belong to (:func:`check_same_contour`).
    parameter : str
        The option, named when the folder holds no rf stage.

    Returns
    -------
    RFResult

    Raises
    ------
    InputError
        No rf stage in ``folder``; a damaged, incomplete or inconsistent one
        (:meth:`RFResult.load`, naming the file); one of another geometry (naming the folder).
    """
    from .result import RFResult

    path = Path(folder)
    if not (path / "rf.json").is_file() or not (path / "fields.npz").is_file():
        raise InputError(parameter, f"{folder} holds no rf stage (rf.json and fields.npz); run "
                                    "`cavityrom rf --out DIR` first")
    rf = RFResult.load(path)
    check_same_contour(rf, geom, str(path))
    return rf
