"""Every function of the curated API (:data:`cavityrom.api.CURATED`) documents each of its
parameters in a numpydoc ``Parameters`` section and its value in ``Returns``.

Oracle: the signature (:func:`inspect.signature`) against the sections numpydoc parses, as
python-control's ``control/tests/docstrings_test.py`` does; the check is shown to fail on a
deliberately broken copy.
"""

from __future__ import annotations

import importlib
import inspect

import pytest
from numpydoc.docscrape import FunctionDoc

from cavityrom.api import CURATED


def _resolve(name: str):
    module, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(module), attr)


def undocumented(func) -> list[str]:
    """What the numpydoc docstring of ``func`` misses: parameters and ``Returns``."""
    doc = FunctionDoc(func)
    documented = set()
    for p in doc["Parameters"]:
        for name in p.name.replace("*", "").split(","):
            documented.add(name.strip())
    missing = [f"parameter {n!r}" for n in inspect.signature(func).parameters
               if n not in ("self", "cls") and n not in documented]
    if not doc["Returns"] and not doc["Yields"]:
        missing.append("a Returns section")
    return missing


@pytest.mark.parametrize("name", CURATED)
def test_curated_function_documents_every_parameter(name):
    func = _resolve(name)
    assert callable(func), name
    assert undocumented(func) == [], f"{name}: undocumented {undocumented(func)}"


def test_the_check_fails_on_an_undocumented_parameter():
    def good(a: int, b: float = 1.0) -> float:
        """Sum.

        Parameters
        ----------
        a : int
            First.
        b : float
            Second.

        Returns
        -------
        float
        """
        return a + b

    def broken(a: int, b: float = 1.0, c: str = "") -> float:
        """Sum.

        Parameters
        ----------
        a : int
            First.
        b : float
            Second.
        """
        return a + b

    assert undocumented(good) == []
    assert undocumented(broken) == ["parameter 'c'", "a Returns section"]


def test_the_type_check_covers_every_curated_module():
    """Oracle: the source file of every curated function (:func:`inspect.getsourcefile`) is among
    the files ``mypy`` checks (``[tool.mypy] files`` in ``pyproject.toml``), so the type check
    of ``.ci/run`` covers the whole curated API."""
    import tomllib
    from pathlib import Path

    import cavityrom

    root = Path(__file__).resolve().parents[1]
    files = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["mypy"]["files"]
    checked = {Path(f).relative_to("src/cavityrom").as_posix() for f in files}
    package = Path(cavityrom.__file__).resolve().parent   # the installed copy in CI
    defining = {Path(inspect.getsourcefile(_resolve(name))).resolve().relative_to(package).as_posix()
                for name in CURATED}
    assert defining - checked == set()
