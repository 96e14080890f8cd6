"""Execute the notebooks of this folder the one way the tests and the documentation's gallery do.

Each notebook runs top to bottom in a fresh kernel, in a working folder of its own, under the
environment :data:`SETTINGS` gives it (a coarse cavity, so that the suite and the docs stay fast;
without these settings a notebook runs on the built-in nine-cell cavity). Its last cell prints one
JSON line, which :func:`execute` returns for the test to check.

The tests (``tests/test_*notebook*.py``, ``tests/test_scripting.py``) execute them; with
``CAVITYROM_EXECUTED_NOTEBOOKS`` set they also keep each executed copy there. The docs build
(``docs/conf.py``) renders such a copy when its cells are those of the notebook, and executes the
notebook itself otherwise: in CI (``.ci/run``) each notebook runs once, not twice.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import nbformat
from nbclient import NotebookClient

from cavityrom._environ import environment

__all__ = ["HERE", "SETTINGS", "NAMES", "execute", "kept_copy", "same_cells"]

HERE = Path(__file__).resolve().parent

_ONE_CELL = ["geometry.cells=1", "mesh.size_mm=2.8"]
#: notebook -> the environment it runs under in the tests and the gallery (None: unset)
SETTINGS: dict[str, dict[str, str | None]] = {
    "00_scripting.ipynb": {"CAVITYROM_NOTEBOOK_OVERRIDES": json.dumps([*_ONE_CELL, "modes.count=6"])},
    "01_modes_and_table2.ipynb": {"CAVITYROM_NOTEBOOK_SIZE_MM": "3.0"},
    "02_rom_and_control.ipynb": {"CAVITYROM_ROM": None, "CAVITYROM_FULL_ROM": None},
    "03_sweeps.ipynb": {"CAVITYROM_NOTEBOOK_OVERRIDES": json.dumps([*_ONE_CELL, "modes.count=3"])},
}
NAMES = tuple(SETTINGS)
#: figures shown in the cell's output (the gallery's pictures), whatever the caller's backend
_INLINE = "module://matplotlib_inline.backend_inline"
#: where the tests keep the executed copies (unset: nowhere)
KEEP_ENV = "CAVITYROM_EXECUTED_NOTEBOOKS"


def execute(name: str, workdir: Path, timeout_s: int = 300) -> tuple[Any, dict[str, Any]]:
    """Run notebook ``name`` in ``workdir``; returns the executed notebook and its last JSON line.

    The kernel gets one BLAS thread, the inline figure backend and the notebook's :data:`SETTINGS`. With
    ``$CAVITYROM_EXECUTED_NOTEBOOKS`` set, the executed copy is written there too.
    """
    nb = nbformat.read(HERE / name, as_version=4)
    with environment({"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": _INLINE,
                       **SETTINGS[name]}):
        NotebookClient(nb, timeout=timeout_s, kernel_name="python3",
                       resources={"metadata": {"path": str(workdir)}}).execute()
    keep = os.environ.get(KEEP_ENV)
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        nbformat.write(nb, Path(keep) / name)
    last = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.output_type == "stream")
    return nb, json.loads(last.strip().splitlines()[-1])


def same_cells(a: Any, b: Any) -> bool:
    """True when two notebooks hold the same cells (type and source), whatever their outputs."""
    return [(c.cell_type, c.source) for c in a.cells] == [(c.cell_type, c.source) for c in b.cells]


def kept_copy(name: str, folder: Path) -> Any | None:
    """The executed copy of ``name`` in ``folder`` if its cells are the notebook's, else None."""
    path = Path(folder) / name
    if not path.exists():
        return None
    kept = nbformat.read(path, as_version=4)
    return kept if same_cells(kept, nbformat.read(HERE / name, as_version=4)) else None
