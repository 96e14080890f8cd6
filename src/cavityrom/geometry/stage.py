"""The geometry stage: contour, wall and mesh of the configured cavity (:func:`build`)."""

from __future__ import annotations

from pathlib import Path

from ..report import Figure, Section
from ..stage import Stage
from .artifact import Cavity, build, summary_markdown
from .cavity import build_geometry

__all__ = ["STAGE"]


def _report(cavity: Cavity, folder: Path) -> list[Section]:
    return [Section("Geometry and mesh", summary_markdown(cavity, heading=False),
                    [Figure(folder / "profile.png", "Profile, wall and mesh zooms")])]


def _check(part) -> None:
    build_geometry(part.geometry)  # feasibility of the profile and the wall, naming the key


STAGE = Stage(name="geometry", title="Geometry and mesh",
              reads=("geometry", "mesh", "material.density_kg_m3"), upstream=(),
              compute=lambda inputs, part: build(part), save=lambda cav, folder: cav.save(folder),
              load=lambda folder, inputs: Cavity.load(folder), report=_report, check=_check)
