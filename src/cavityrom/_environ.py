"""Environment variables set for the length of a ``with`` block, then restored.

Child processes started inside the block (Dask workers, notebook kernels) inherit them.

Examples
--------
>>> import os
>>> with environment({"CAVITYROM_EXAMPLE": "1"}):
...     os.environ["CAVITYROM_EXAMPLE"]
'1'
>>> "CAVITYROM_EXAMPLE" in os.environ
False
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping

__all__ = ["environment"]


def _put(name: str, value: str | None) -> None:
    if value is None:
        os.environ.pop(name, None)
    else:
        os.environ[name] = value


@contextlib.contextmanager
def environment(values: Mapping[str, str | None]) -> Iterator[None]:
    """Set ``values`` in :data:`os.environ` (None: unset) inside the block, then restore the
    previous values (unset where there were none)."""
    old = {name: os.environ.get(name) for name in values}
    try:
        for name, value in values.items():
            _put(name, value)
        yield
    finally:
        for name, value in old.items():
            _put(name, value)
