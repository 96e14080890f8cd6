"""cavityrom: mechanical modes, reduced-order model and vibration control of SRF cavities.

Stages (one subpackage each, one artifact each, data flows one way):
``geometry`` -> ``fem`` -> ``rom`` -> ``control``, with ``compare`` beside ``fem``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .config import Config, default_config, load_config
from .errors import InputError, SolverError

__all__ = ["__version__", "Config", "default_config", "load_config", "InputError", "SolverError"]
