"""Checks of ``cavityrom detuning`` that can fail before any work: its upstream folders.

The detuning stage reads the modes (``--modes DIR``) and the π mode (``--rf DIR``) of one
cavity. :func:`check_upstream` refuses a damaged folder (the loaders' own checks), modes of
another model than the config, an rf stage of another contour, and, when the π mode is to be
solved here, an RF mesh beyond its bound.
"""

from __future__ import annotations

from typing import Any

__all__ = ["check_upstream"]


def check_upstream(config: Any, modes: Any = None, rf: Any = None) -> None:
    """Check the upstream folders of the detuning stage, or the stages computed in their place.

    Parameters
    ----------
    config : Config
        The command's configuration.
    modes : str or Path, optional
        ``--modes DIR`` (:func:`cavityrom.fem.checks.check_modes_folder`: same geometry, mesh
        and material as ``config``).
    rf : str or Path, optional
        ``--rf DIR`` (:func:`cavityrom.rf.checks.check_rf_folder`: readable and of the
        config's inner contour); without it the π mode is solved, and its vacuum mesh is
        bounded (:func:`cavityrom.rf.checks.check_rf_mesh`).

    Raises
    ------
    InputError
        Naming the option, the folder or the file.
    """
    from ..fem.checks import check_modes_folder
    from ..geometry import build_geometry
    from ..rf.checks import check_rf_folder, check_rf_mesh

    if modes is not None:
        check_modes_folder(modes, config, "--modes")
    if rf is not None:
        check_rf_folder(rf, build_geometry(config.geometry), "--rf")
    else:
        check_rf_mesh(config)
