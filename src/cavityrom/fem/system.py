"""Assembly of the stiffness and mass matrices of one Fourier harmonic.

K and M are assembled once per harmonic on the whole mesh; every support reuses them and only
picks its clamped degrees of freedom (:meth:`HarmonicSystem.clamped_dofs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import skfem
from skfem import Basis, ElementTriP2, ElementVector, asm

from ..config import MaterialConfig
from ..errors import InputError
from .forms import mass_form, scalar_mass_form, stiffness_form
from .supports import CLAMPED_BOUNDARIES, check_harmonic, check_support

__all__ = ["HarmonicSystem", "assemble", "harmonic_basis", "COMPONENTS"]

#: displacement components of the vector field, in basis order
COMPONENTS = ("r", "z", "theta")


@dataclass
class HarmonicSystem:
    """Stiffness and mass of one Fourier harmonic on an r-z mesh.

    Attributes
    ----------
    harmonic : int
        Fourier harmonic n >= 0.
    basis : skfem.Basis
        ``ElementVector(ElementTriP2(), 3)``, components (U_r, U_z, U_θ).
    K, M : scipy.sparse.csr_matrix
        Full stiffness (N/m) and mass (kg) matrices, θ-integral included (2π for n = 0, π for
        n >= 1): ``x @ M @ x`` is twice the kinetic energy of the 3-D body per unit velocity².
    facets : dict
        Boundary name -> facet indices (``end_left``, ``end_right``, ``mid``, ...).
    material : MaterialConfig
        The material the matrices were assembled with.
    """

    harmonic: int
    basis: Basis
    K: sp.csr_matrix
    M: sp.csr_matrix
    facets: dict[str, np.ndarray]
    material: MaterialConfig | None = None
    _dof_cache: dict = field(default_factory=dict, repr=False)

    @property
    def ndof(self) -> int:
        """Number of unknowns (3 per P2 node)."""
        return int(self.basis.N)

    @property
    def component_dofs(self) -> dict[str, np.ndarray]:
        """Component name (``r``, ``z``, ``theta``) -> its dof indices."""
        if "components" not in self._dof_cache:
            self._dof_cache["components"] = dict(zip(COMPONENTS, self.basis.split_indices()))
        return self._dof_cache["components"]

    def clamped_dofs(self, bc: str) -> np.ndarray:
        """All three components on the boundaries that support ``bc`` clamps (sorted)."""
        check_support(bc)
        key = ("clamped", bc)
        if key not in self._dof_cache:
            dofs = [np.zeros(0, dtype=np.int64)]
            for name in CLAMPED_BOUNDARIES[bc]:
                if name not in self.facets or len(self.facets[name]) == 0:
                    raise InputError(
                        "facets", f"support {bc!r} clamps boundary {name!r}, which the mesh lacks "
                        f"(has: {', '.join(sorted(self.facets)) or 'none'})")
                dofs.append(self.basis.get_dofs(facets=np.asarray(self.facets[name])).all())
            self._dof_cache[key] = np.unique(np.concatenate(dofs)).astype(np.int64)
        return self._dof_cache[key]

    def free_dofs(self, bc: str) -> np.ndarray:
        """The complement of :meth:`clamped_dofs` (sorted)."""
        return np.setdiff1d(np.arange(self.ndof), self.clamped_dofs(bc))

    def axial_unit_displacement(self) -> np.ndarray:
        """The dof vector of a uniform axial displacement U_z = 1 (P2 interpolates it exactly)."""
        e = np.zeros(self.ndof)
        e[self.component_dofs["z"]] = 1.0
        return e


def harmonic_basis(mesh: skfem.MeshTri2, intorder: int = 4) -> Basis:
    """The field of every harmonic: ``ElementVector(ElementTriP2(), 3)``, (U_r, U_z, U_θ)."""
    return Basis(mesh, ElementVector(ElementTriP2(), 3), intorder=intorder)


def _mass(basis: Basis, n: int, density_kg_m3: float) -> sp.csr_matrix:
    """Vector mass matrix; via the scalar P2 mass ⊗ I₃ when the dofs are interleaved."""
    comp = basis.split_indices()
    N = basis.N // 3
    if all(np.array_equal(comp[c], 3 * np.arange(N) + c) for c in range(3)):
        scalar = Basis(basis.mesh, ElementTriP2(), quadrature=basis.quadrature)
        Ms = asm(scalar_mass_form(n, density_kg_m3), scalar)
        return sp.csr_matrix(sp.kron(Ms, sp.identity(3, format="csr"), format="csr"))
    return sp.csr_matrix(asm(mass_form(n, density_kg_m3), basis))


def _check_material(material: MaterialConfig) -> None:
    if not isinstance(material, MaterialConfig):
        raise InputError("material", f"must be a MaterialConfig, got {type(material).__name__}")
    material.validate("material")


def assemble(
    mesh: skfem.MeshTri2,
    facets: dict[str, np.ndarray],
    material: MaterialConfig,
    harmonic: int,
    intorder: int = 4,
    end_mass_kg: tuple[float, float] = (0.0, 0.0),
) -> HarmonicSystem:
    """Assemble K and M of Fourier harmonic ``harmonic`` on an r-z mesh.

    Parameters
    ----------
    mesh : skfem.MeshTri2
        Second-order triangles, ``p[0] = r > 0``, ``p[1] = z`` (m).
    facets : dict
        Boundary name -> facet indices, as from ``CavityMesh.to_skfem`` or :func:`tube_mesh`.
    material : MaterialConfig
        Young's modulus, Poisson ratio, density (validated here).
    harmonic : int
        Fourier harmonic n >= 0.
    intorder : int
        Quadrature order (4 integrates the P2 stiffness exactly up to the r and 1/r weights).
    end_mass_kg : (float, float)
        Lumped masses on the end faces (``geometry.end_mass_kg``), added to M by
        :func:`cavityrom.fem.endmass.end_mass_matrix`.

    Returns
    -------
    HarmonicSystem

    Raises
    ------
    InputError
        n < 0, a bad material, or a mesh that touches or crosses the axis (r <= 0).

    Examples
    --------
    >>> from cavityrom.config import default_config
    >>> from cavityrom.fem.tube import tube_mesh
    >>> mesh, facets = tube_mesh(0.039, 0.0028, 0.3, n_radial=1, n_axial=10)
    >>> sys0 = assemble(mesh, facets, default_config().material, harmonic=0)
    >>> round(float(sys0.axial_unit_displacement() @ sys0.M @ sys0.axial_unit_displacement()), 4)
    1.8273
    """
    n = check_harmonic(harmonic)
    _check_material(material)
    if not isinstance(mesh, skfem.MeshTri2):
        raise InputError("mesh", f"must be a skfem.MeshTri2 (second-order triangles), got "
                                 f"{type(mesh).__name__}")
    if np.min(mesh.p[0]) <= 0:
        raise InputError("mesh", "all nodes need r > 0: the wall may not touch the axis "
                                 f"(min r = {np.min(mesh.p[0])!r} m)")
    basis = harmonic_basis(mesh, intorder)
    K = asm(stiffness_form(n, material.youngs_modulus_pa, material.poisson_ratio), basis)
    M = _mass(basis, n, material.density_kg_m3)
    if any(end_mass_kg):  # additive term of the end masses (issue 16)
        from .endmass import end_mass_matrix

        M = M + end_mass_matrix(basis, facets, end_mass_kg, n)
    return HarmonicSystem(
        harmonic=n,
        basis=basis,
        K=sp.csr_matrix(K),
        M=sp.csr_matrix(M),
        facets={k: np.asarray(v) for k, v in facets.items()},
        material=material,
    )
