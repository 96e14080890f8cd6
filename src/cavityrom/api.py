"""The curated public API: the functions and classes a user of cavityrom starts from.

One deliberate list (:data:`CURATED`), not every name in an ``__all__``: the documentation's API
reference is generated from it (``docs/conf.py``), and ``tests/test_docstrings.py`` fails when one
of its functions leaves a parameter undocumented (numpydoc ``Parameters``) or a value without
``Returns`` (in the style of python-control's ``docstrings_test.py``).

Examples
--------
>>> "cavityrom.fem.solve" in CURATED
True
"""

from __future__ import annotations

__all__ = ["CURATED", "SECTIONS"]

#: heading -> dotted names, in the order of the workflow
SECTIONS: dict[str, tuple[str, ...]] = {
    "Configuration": ("cavityrom.config.load_config", "cavityrom.config.default_config"),
    "Geometry": ("cavityrom.geometry.build", "cavityrom.geometry.build_geometry",
                 "cavityrom.geometry.mesh_geometry"),
    "Modes": ("cavityrom.fem.solve", "cavityrom.fem.compute_modes", "cavityrom.fem.assemble"),
    "Table 2": ("cavityrom.compare.table2",),
    "RF": ("cavityrom.rf.analyse",),
    "Detuning": ("cavityrom.detuning.analyse",),
    "Reduced-order model": ("cavityrom.rom.reduce", "cavityrom.rom.detuning_plant",
                            "cavityrom.rom.build_rom"),
    "Control": ("cavityrom.control.design", "cavityrom.control.design_controller"),
    "LLRF": ("cavityrom.llrf.analyse",),
    "Running stages": ("cavityrom.pipeline.run_pipeline", "cavityrom.graph.run_command",
                       "cavityrom.graph.evaluate"),
    "Studies": ("cavityrom.sweep.run_sweep", "cavityrom.sweep.reduced_model",
                "cavityrom.rb.build_reduced_model", "cavityrom.calibrate.calibrate"),
}

#: every curated name
CURATED: tuple[str, ...] = tuple(name for names in SECTIONS.values() for name in names)
