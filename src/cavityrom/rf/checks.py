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
cavityrom.errors.InputError: rf.mesh_size_mm: 0.3 mm (wall 0.3 mm) would give ... triangles ...
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .mesh import MAX_VACUUM_ELEMENTS, check_vacuum_mesh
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
    from ..config import RFConfig
    from ..geometry import build_geometry
    from .mesh import estimate_vacuum_elements

    config.rf.validate("rf")
    default = RFConfig()
    _check_lower_bound(config, default)  # a cavity too large to build in a second is refused first
    geom = build_geometry(config.geometry)
    try:
        return check_vacuum_mesh(geom.segments_mm, config.rf.mesh_size_mm,
                                 config.rf.wall_mesh_size_mm)
    except InputError:
        at_default = estimate_vacuum_elements(geom.segments_mm, default.mesh_size_mm,
                                              default.wall_mesh_size_mm)
        if at_default <= MAX_VACUUM_ELEMENTS:
            raise
    # even the default sizes give too large a mesh: the cavity itself is too large
    raise InputError("geometry.cells", _too_large(geom.cells, at_default, default))


def _check_lower_bound(config: Any, default: Any) -> None:
    """Refuse before building the geometry when a lower bound of the vacuum mesh is over the
    limit: the area under the contour is at least the smallest radius times its axial length,
    and the wall layer follows the contour length (:func:`cavityrom.geometry.budget.contour_length_mm`,
    three half-cells, no whole geometry)."""
    from ..geometry.budget import contour_length_mm, smallest_radius_mm

    g, rf = config.geometry, config.rf
    length = contour_length_mm(g)
    axial = sum(g.beam_pipe_length_mm) + (g.end_cell_left.L + g.end_cell_right.L
                                          + (2 * g.cells - 2) * g.mid_cell.L if g.cells else 0.0)
    r_min = smallest_radius_mm(g)

    def bound(h: float, w: float) -> float:
        w = min(w, h)
        return 2.3 * (r_min * axial / h**2 + 2.5 * length / w - 2.0 * length / h)

    if bound(rf.mesh_size_mm, rf.wall_mesh_size_mm) <= MAX_VACUUM_ELEMENTS:
        return
    at_default = bound(default.mesh_size_mm, default.wall_mesh_size_mm)
    if at_default > MAX_VACUUM_ELEMENTS:
        raise InputError("geometry.cells", _too_large(g.cells, at_default, default, "at least"))
    wall = bound(rf.mesh_size_mm, rf.wall_mesh_size_mm) - bound(rf.mesh_size_mm, rf.mesh_size_mm)
    key = "rf.wall_mesh_size_mm" if wall > bound(rf.mesh_size_mm, rf.mesh_size_mm) else "rf.mesh_size_mm"
    raise InputError(key, f"{rf.mesh_size_mm:g} mm (wall {rf.wall_mesh_size_mm:g} mm) would give "
                          f"at least {bound(rf.mesh_size_mm, rf.wall_mesh_size_mm):.2g} triangles in "
                          f"the vacuum mesh, more than the {MAX_VACUUM_ELEMENTS:.3g} allowed; use a "
                          f"larger {key}")


def _too_large(cells: int, estimate: float, default: Any, how: str = "about") -> str:
    return (f"a {cells}-cell cavity gives {how} {estimate:.2g} triangles in the vacuum mesh "
            f"even at the default rf mesh sizes ({default.mesh_size_mm:g}/"
            f"{default.wall_mesh_size_mm:g} mm), more than the {MAX_VACUUM_ELEMENTS:.3g} allowed; "
            "use fewer cells or shorter beam pipes")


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
