"""Execute notebooks/01_modes_and_table2.ipynb (coarse mesh) and check the numbers it reports."""

from __future__ import annotations

from gallery import execute


def test_notebook_01_runs_and_reports_physics(tmp_path):
    """Oracles: a free 3-D body has exactly 6 rigid-body modes (3 translations, 3 rotations);
    f ∝ sqrt(E) — quadrupling E doubles every frequency (to 1e-6); Table 2 has 24 entries.
    The notebook runs top to bottom in a fresh kernel on a 3 mm mesh."""
    _, result = execute("01_modes_and_table2.ipynb", tmp_path)
    assert result["size_mm"] == 3.0
    assert result["rigid_free_free"] == 6
    assert result["rows"] == 24
    assert result["e_scaling_error"] < 1e-6
    assert (tmp_path / "table2.png").stat().st_size > 0
    assert (tmp_path / "lines.png").stat().st_size > 0
