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
from typing import Any

from .mesh import check_vacuum_mesh
from .tuning import check_tune_options, check_tune_target

__all__ = ["check_rf_mesh", "check_options"]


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
