"""The options of ``cavityrom rom``, declared once: the command and the preflight check them here.

``--bc``, ``--modes`` and ``--fmax`` stand for the config keys ``rom.bc``, ``rom.modes`` and
``rom.fmax_hz`` and are checked by those keys' declarations, as explicit values (the keys'
automatic 0 is not an option value); ``--check-frequencies`` is the command's own.

Examples
--------
>>> check_rom_options({"fmax": 0.0})
Traceback (most recent call last):
...
cavityrom.errors.InputError: --fmax: must be a number in (0, 100000] Hz, got 0.0 (0 = automatic, a config value only)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..config import Bound, check_value, validate_value

__all__ = ["KEY_OPTIONS", "CHECK_FREQUENCIES", "check_rom_options"]

#: option (its ``vars(args)`` name) -> (the option as typed, the config key it stands for)
KEY_OPTIONS = {"bc": ("--bc", "rom.bc"), "modes": ("--modes", "rom.modes"),
               "fmax": ("--fmax", "rom.fmax_hz")}
#: ``--check-frequencies``: one direct FE solve each (0.1 s on the default mesh)
CHECK_FREQUENCIES = Bound("frequencies of the ROM vs full FE check; 0 = skip", lo=0, hi=5000)


def check_rom_options(options: Mapping[str, Any]) -> None:
    """Check the options of ``cavityrom rom`` that are given (``None`` = not given).

    Parameters
    ----------
    options : mapping
        ``vars(args)`` of the command: ``bc``, ``modes``, ``fmax``, ``check_frequencies``.

    Raises
    ------
    InputError
        Naming the option as typed, with the value and what is allowed.
    """
    for name, (option, key) in KEY_OPTIONS.items():
        if options.get(name) is not None:
            validate_value(key, options[name], option, given=True)
    if options.get("check_frequencies") is not None:
        check_value("--check-frequencies", options["check_frequencies"], int, CHECK_FREQUENCIES)
