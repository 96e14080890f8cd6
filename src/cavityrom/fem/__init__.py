"""cavityrom.fem: Fourier-harmonic axisymmetric modal analysis in scikit-fem.

The r-z section of an axisymmetric body and a Fourier expansion in θ give every 3-D mode of
it at 2-D cost: harmonic n = 0 holds the longitudinal/radial and the torsional modes, n = 1 the
bending modes, n >= 2 the shell modes (each n >= 1 mode is a pair in 3-D).

Examples
--------
>>> from cavityrom.config import default_config
>>> from cavityrom.fem import assemble, solve_modes, tube_mesh
>>> mesh, facets = tube_mesh(0.039, 0.0028, 0.5, n_radial=1, n_axial=40)
>>> system = assemble(mesh, facets, default_config().material, harmonic=0)
>>> sol = solve_modes(system, "fixed-free", count=2)
>>> sol.frequencies_hz.shape
(2,)
"""

from .classify import FAMILIES, classify, effective_axial_mass, energy_shares, multiplicity
from .eigen import EigenSolution, solve_modes
from .endmass import end_mass_matrix
from .modal import compute_modes, modes_of
from .result import MODES_SCHEMA, ModalResult, Mode
from .stage import load_modes, operators, save_outputs, solve
from .supports import CLAMPED_BOUNDARIES, SUPPORTS, rigid_body_fields, rigid_mode_count
from .system import COMPONENTS, FourierOperators, HarmonicSystem, assemble, harmonic_basis
from .tube import tube_mesh

__all__ = [
    "solve", "operators", "load_modes", "save_outputs",
    "assemble",
    "HarmonicSystem",
    "FourierOperators",
    "end_mass_matrix",
    "solve_modes",
    "EigenSolution",
    "compute_modes",
    "modes_of",
    "ModalResult",
    "Mode",
    "MODES_SCHEMA",
    "FAMILIES",
    "classify",
    "energy_shares",
    "effective_axial_mass",
    "multiplicity",
    "tube_mesh",
    "SUPPORTS",
    "CLAMPED_BOUNDARIES",
    "COMPONENTS",
    "rigid_mode_count",
    "rigid_body_fields",
    "harmonic_basis",
]
