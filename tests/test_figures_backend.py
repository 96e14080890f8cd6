"""The library draws without pyplot: a caller's matplotlib backend and figures stay as they were.

Oracle: matplotlib's own state before and after cavityrom draws (the backend a notebook or an
application chose, pyplot's list of open figures), and the PNG signature of the files written.
"""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path

import matplotlib

from cavityrom.config import default_config
from cavityrom.rom.model import ModalROM

ROM = Path(__file__).parent / "data" / "rom_tesla_like_3modes.json"
PNG = b"\x89PNG\r\n\x1a\n"


def test_figures_leave_the_callers_backend_and_pyplot_alone(tmp_path):
    import matplotlib.pyplot as plt

    import cavityrom.rom.plots
    from cavityrom.geometry import build_geometry, mesh_geometry
    from cavityrom.geometry.plot import plot_profile

    before = matplotlib.get_backend()
    matplotlib.use("svg")                     # what a caller chose: not the Agg the PNGs need
    try:
        plots = importlib.reload(cavityrom.rom.plots)   # a figure module imported after the choice
        written = [plots.plot_couplings(tmp_path / "couplings.png", ModalROM.load(ROM))]
        geom = build_geometry(dataclasses.replace(default_config().geometry, cells=0))
        written.append(plot_profile(geom, mesh_geometry(geom, 4.0), tmp_path / "profile.png"))
        assert matplotlib.get_backend() == "svg"
        assert plt.get_fignums() == []        # nothing registered with pyplot, nothing to close
        assert all(p.read_bytes()[:8] == PNG for p in written)
    finally:
        matplotlib.use(before)
