"""Exceptions that carry the name of the offending input.

The command line turns an :class:`InputError` into one line on stderr and exit code 2,
without a traceback.
"""

from __future__ import annotations

import re

__all__ = ["InputError", "SolverError"]

# numpy scalar reprs (``np.float64(-0.0418)``, ``np.int64(3)``) as the user would write them
_NUMPY_REPR = re.compile(r"\bnp\.(?:float|int|uint|complex|bool_?)\w*\((.*?)\)")


def _user_terms(text: str) -> str:
    """One line, numbers as a user writes them (``np.float64(-0.04)`` -> ``-0.04``)."""
    return " ".join(_NUMPY_REPR.sub(r"\1", str(text)).split())


class InputError(ValueError):
    """Bad user input: names the parameter and what is allowed.

    Parameters
    ----------
    parameter : str
        Dotted name of the offending parameter, e.g. ``"geometry.wall_thickness_mm"``, or the
        option or file that holds the bad value (``"--config"``, ``"out/rom.json"``).
    message : str
        What is wrong and what is allowed, e.g. ``"must be > 0 mm, got -1"``. Kept to one line;
        numpy scalar reprs are shown as plain numbers.

    Examples
    --------
    >>> str(InputError("mesh.size_mm", "must be > 0, got 0"))
    'mesh.size_mm: must be > 0, got 0'
    >>> import numpy as np
    >>> str(InputError("control.observer_poles", f"pole {np.float64(-0.5)!r} is\\nbad"))
    'control.observer_poles: pole -0.5 is bad'
    """

    def __init__(self, parameter: str, message: str):
        self.parameter = _user_terms(parameter)
        self.message = _user_terms(message)
        super().__init__(f"{self.parameter}: {self.message}")

    def __reduce__(self):  # pickled whole (a pipeline stage computed in a child process)
        return type(self), (self.parameter, self.message)


class SolverError(RuntimeError):
    """A numerical step failed (e.g. an eigen solve that did not converge)."""
