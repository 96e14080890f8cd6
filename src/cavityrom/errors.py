"""Exceptions that carry the name of the offending input.

The command line turns an :class:`InputError` into one line on stderr and exit code 2,
without a traceback.
"""

from __future__ import annotations

__all__ = ["InputError", "SolverError"]


class InputError(ValueError):
    """Bad user input: names the parameter and what is allowed.

    Parameters
    ----------
    parameter : str
        Dotted name of the offending parameter, e.g. ``"geometry.wall_thickness_mm"``.
    message : str
        What is wrong and what is allowed, e.g. ``"must be > 0 mm, got -1"``.

    Examples
    --------
    >>> str(InputError("mesh.size_mm", "must be > 0, got 0"))
    'mesh.size_mm: must be > 0, got 0'
    """

    def __init__(self, parameter: str, message: str):
        self.parameter = parameter
        self.message = message
        super().__init__(f"{parameter}: {message}")


class SolverError(RuntimeError):
    """A numerical step failed (e.g. an eigen solve that did not converge)."""
