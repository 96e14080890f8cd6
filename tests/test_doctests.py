"""The docstring examples of every module run and give what they print (doctest as the oracle)."""

import doctest
import importlib
import pkgutil

import pytest

import cavityrom

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _modules_with_examples() -> list[str]:
    names = ["cavityrom"] + sorted(m.name for m in pkgutil.walk_packages(cavityrom.__path__, "cavityrom."))
    finder = doctest.DocTestFinder()
    return [n for n in names if any(t.examples for t in finder.find(importlib.import_module(n)))]


@pytest.mark.parametrize("name", _modules_with_examples())
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=FLAGS)
    assert result.attempted > 0 and result.failed == 0, f"{result.failed} of {result.attempted} failed"
