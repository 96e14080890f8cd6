"""cavityrom.rom: modal reduced-order model of the longitudinal modes (paper eqs. 18-38).

From the n = 0 FE system and its modes: the longitudinal family (torsional and radial modes
excluded, with the reason), diagonal modal mass and stiffness with modal damping, actuator
vector b from the virtual work of the tuner's end tractions and sensor row c = mean axial
displacement of the left end face, optional static correction; checked against a direct solve
of the full FE harmonic response. The paper's uniform-rod model is a second ROM source.

Examples
--------
>>> from cavityrom.config import default_config
>>> from cavityrom.fem import assemble, tube_mesh
>>> from cavityrom.rom import build_rom
>>> mesh, facets = tube_mesh(0.039, 0.0028, 1.0, n_radial=1, n_axial=60)
>>> system = assemble(mesh, facets, default_config().material, harmonic=0)
>>> rom = build_rom(system, bc="free-free", modes=2)
>>> rom.n_modes, rom.to_statespace().nstates
(2, 4)
"""

from .analytic import UniformRod, fit_wave_speed, paper_input_vectors, rod_rom
from .boundary import actuator_load_vector, face_load_vector, harmonic_response, sensor_row, static_response
from .build import KEEP_CHOICES, build_rom
from .check import ResponseCheck, check_response, effective_mass_check, rod_table
from .model import ROM_BCS, ROM_SCHEMA, ModalROM, check_rom_bc
from .reduction import RomAnalysis, analyse, detuning_plant, reduce, rom_options, spillover_model
from .stage import RomSet

__all__ = [
    "reduce", "analyse", "spillover_model", "detuning_plant", "rom_options", "RomAnalysis", "RomSet",
    "ModalROM",
    "ROM_SCHEMA",
    "ROM_BCS",
    "check_rom_bc",
    "build_rom",
    "KEEP_CHOICES",
    "actuator_load_vector",
    "face_load_vector",
    "sensor_row",
    "static_response",
    "harmonic_response",
    "check_response",
    "ResponseCheck",
    "effective_mass_check",
    "rod_table",
    "UniformRod",
    "rod_rom",
    "fit_wave_speed",
    "paper_input_vectors",
]
