"""cavityrom: mechanical modes, reduced-order model and vibration control of SRF cavities.

Stages (one subpackage each, one artifact each, data flows one way):
``geometry`` -> ``fem`` -> ``rom`` -> ``control``, with ``compare`` beside ``fem`` and ``rf``
(the accelerating mode of the same contour) beside ``geometry``, ``detuning`` after ``rf``, and
``llrf`` (the cavity field with the RF and piezo loops closed) after ``control``.
The stage subpackages and their main entry points are imported on first use, so that
``import cavityrom`` (and ``cavityrom --help``) stays fast.

Examples
--------
>>> import cavityrom
>>> cfg = cavityrom.load_config(overrides=["geometry.cells=0"])
>>> geom = cavityrom.build_geometry(cfg.geometry)
>>> round(geom.total_length_mm, 1)
240.0
"""

from __future__ import annotations

import importlib
import logging as _logging  # noqa: E402
from typing import Any

from ._version import __version__  # noqa: E402
from .config import Config, default_config, load_config  # noqa: E402
from .errors import InputError, SolverError  # noqa: E402

# the library is silent unless the application configures logging (the CLI does)
_logging.getLogger(__name__).addHandler(_logging.NullHandler())

#: public name -> (module, attribute or None for the module itself), imported on first use
_LAZY = {
    "geometry": ("cavityrom.geometry", None),
    "fem": ("cavityrom.fem", None),
    "compare": ("cavityrom.compare", None),
    "rom": ("cavityrom.rom", None),
    "control": ("cavityrom.control", None),
    "rf": ("cavityrom.rf", None),
    "detuning": ("cavityrom.detuning", None),
    "llrf": ("cavityrom.llrf", None),
    "sweep": ("cavityrom.sweep", None),
    "calibrate": ("cavityrom.calibrate", None),
    "rb": ("cavityrom.rb", None),
    "build_geometry": ("cavityrom.geometry", "build_geometry"),
    "mesh_geometry": ("cavityrom.geometry", "mesh_geometry"),
    "assemble": ("cavityrom.fem", "assemble"),
    "compute_modes": ("cavityrom.fem", "compute_modes"),
    "ModalResult": ("cavityrom.fem", "ModalResult"),
    "table2": ("cavityrom.compare", "table2"),
    "ModalROM": ("cavityrom.rom", "ModalROM"),
    "build_rom": ("cavityrom.rom", "build_rom"),
    "design_controller": ("cavityrom.control", "design_controller"),
    "run_control_study": ("cavityrom.control", "run_control_study"),
    "run_pipeline": ("cavityrom.pipeline", "run_pipeline"),
    "run_command": ("cavityrom.graph", "run_command"),
    "Cache": ("cavityrom.cache", "Cache"),
    "STAGES": ("cavityrom.registry", "STAGES"),
}

__all__ = ["__version__", "Config", "default_config", "load_config", "InputError", "SolverError",
           *_LAZY]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'cavityrom' has no attribute {name!r}")
    module_name, attribute = _LAZY[name]
    module = importlib.import_module(module_name)
    value = module if attribute is None else getattr(module, attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
