"""Execute notebooks/01_modes_and_table2.ipynb (coarse mesh) and check the numbers it reports."""

from __future__ import annotations

import json
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "01_modes_and_table2.ipynb"


def test_notebook_01_runs_and_reports_physics(tmp_path, monkeypatch):
    """Oracles: a free 3-D body has exactly 6 rigid-body modes (3 translations, 3 rotations);
    f ∝ sqrt(E) — quadrupling E doubles every frequency (to 1e-6); Table 2 has 24 entries.
    The notebook runs top to bottom in a fresh kernel on a 3 mm mesh."""
    monkeypatch.setenv("CAVITYROM_NOTEBOOK_SIZE_MM", "3.0")
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    last = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.output_type == "stream")
    result = json.loads(last.strip().splitlines()[-1])
    assert result["size_mm"] == 3.0
    assert result["rigid_free_free"] == 6
    assert result["rows"] == 24
    assert result["e_scaling_error"] < 1e-6
    assert (tmp_path / "table2.png").stat().st_size > 0
    assert (tmp_path / "lines.png").stat().st_size > 0
