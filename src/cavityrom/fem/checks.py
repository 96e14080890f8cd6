"""Checks of a modes folder given to a later stage (``table2 --modes``, ``detuning --modes``).

:func:`check_modes_folder` reads the folder with :meth:`ModalResult.load` (which refuses a
damaged or inconsistent ``modes.json``/``modes.npz``, :func:`~cavityrom.fem.result.check_modal_files`)
and refuses modes of another model than the configuration, naming the folder.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import InputError
from .result import ModalResult

__all__ = ["check_modes_folder", "MODEL_SECTIONS"]

#: the config sections a modes folder must share with the config it is used with
MODEL_SECTIONS = ("geometry", "mesh", "material")


def check_modes_folder(folder: Any, config: Any, parameter: str = "--modes",
                       sections: Sequence[str] = MODEL_SECTIONS) -> ModalResult:
    """The modal result in ``folder``, read, checked and of the same model as ``config``.

    Parameters
    ----------
    folder : str or Path
        A folder written by ``cavityrom modes`` (``modes.json``, ``modes.npz``, ``mesh.msh``).
    config : Config
        The configuration of the command that uses the modes.
    parameter : str
        The option that named the folder.
    sections : sequence of str
        Config sections that must be equal (default :data:`MODEL_SECTIONS`).

    Returns
    -------
    ModalResult
        Without its cavity attached (:func:`cavityrom.fem.load_modes` attaches it).

    Raises
    ------
    InputError
        Naming the option and the folder (not a folder, no ``mesh.msh``, another model) or the
        damaged file.

    Examples
    --------
    >>> from cavityrom.config import load_config
    >>> check_modes_folder("no/such/folder", load_config())
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: --modes: no/such/folder is not a folder written by `cavityrom modes`
    """
    d = Path(folder)
    if not d.is_dir():
        raise InputError(parameter, f"{d} is not a folder written by `cavityrom modes`")
    result = ModalResult.load(d)
    want = config.to_dict()
    for section in sections:
        if result.config.get(section) != want[section]:
            raise InputError(parameter, f"{d}: the modes were computed with a different "
                                        f"[{section}] section than this config")
    if not (d / "mesh.msh").is_file():
        raise InputError(parameter, f"{d} lacks mesh.msh, the mesh the mode shapes live on")
    return result
