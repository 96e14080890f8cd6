"""Assembly of the stiffness and mass matrices of one Fourier harmonic.

K and M are assembled once per harmonic on the whole mesh; every support reuses them and only
picks its clamped degrees of freedom (:meth:`HarmonicSystem.clamped_dofs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import skfem
from skfem import Basis, ElementTriP2, ElementVector

from ..config import MaterialConfig
from ..errors import InputError
from .endmass import check_end_mass, end_mass_matrix
from .energy import RankOneStiffness, StrainEnergy
from .forms import local_mass, local_stiffness_parts, scalar_grams
from .supports import CLAMPED_BOUNDARIES, check_harmonic, check_support

__all__ = ["HarmonicSystem", "FourierOperators", "assemble", "harmonic_basis", "COMPONENTS",
           "GroupOperators", "group_operators"]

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
    strain_operator : StrainEnergy or None
        The strain energy of K's volume part as a sum of non-negative terms
        (:mod:`cavityrom.fem.energy`); None for a K given without one.
    springs : tuple of RankOneStiffness
        Rank-one terms k a aᵀ included in K (end springs, :mod:`cavityrom.fem.springs`).
    """

    harmonic: int
    basis: Basis
    K: sp.csr_matrix
    M: sp.csr_matrix
    facets: dict[str, np.ndarray]
    material: MaterialConfig | None = None
    _dof_cache: dict = field(default_factory=dict, repr=False)
    strain_operator: StrainEnergy | None = field(default=None, repr=False)
    springs: tuple[RankOneStiffness, ...] = ()

    def stiffness_energy(self, X: np.ndarray) -> np.ndarray | float | None:
        """xᵀKx of each column of ``X`` (full-length dof vectors) as a sum of non-negative terms.

        Eq. (1) of :mod:`cavityrom.fem.energy`: the strain energy of harmonic n at the assembly's
        quadrature points plus k (aᵀx)² of each of :attr:`springs`. None when the system has no
        :attr:`strain_operator` (callers then use K itself).
        """
        if self.strain_operator is None:
            return None
        X = np.asarray(X, dtype=float)
        block = X.reshape(self.ndof, -1)
        energy = self.strain_operator(block, self.harmonic)
        for spring in self.springs:
            energy = energy + spring.energy(block)
        return energy if X.ndim > 1 else float(energy[0])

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
        key = ("free", bc)
        if key not in self._dof_cache:
            self._dof_cache[key] = np.setdiff1d(np.arange(self.ndof), self.clamped_dofs(bc))
        return self._dof_cache[key]

    def axial_unit_displacement(self) -> np.ndarray:
        """The dof vector of a uniform axial displacement U_z = 1 (P2 interpolates it exactly)."""
        e = np.zeros(self.ndof)
        e[self.component_dofs["z"]] = 1.0
        return e


def harmonic_basis(mesh: skfem.MeshTri2, intorder: int = 4) -> Basis:
    """The field of every harmonic: ``ElementVector(ElementTriP2(), 3)``, (U_r, U_z, U_θ)."""
    return Basis(mesh, ElementVector(ElementTriP2(), 3), intorder=intorder)


class _Pattern:
    """CSR patterns of the vector stiffness and mass, and the scatter of element entries into them.

    Built from the *scalar* P2 connectivity (9x fewer pairs than the vector one): scikit-fem
    numbers the vector dofs interleaved, dof = 3·node + c, so vector row 3i + c holds the columns
    3j + d of every scalar neighbour j of node i (all d for K, d = c for the component-diagonal
    M), in sorted order. Element matrices come component-major, K as (c, d, e, a, b) and M as
    (c, e, a, b); :meth:`sum` adds them into CSR data with one ``bincount``.
    """

    def __init__(self, nodes: np.ndarray, vector_dofs: np.ndarray):
        nloc, ne = nodes.shape
        nn = vector_dofs.shape[1]
        if not np.array_equal(vector_dofs, 3 * np.arange(nn) + np.arange(3)[:, None]):
            raise NotImplementedError("FourierOperators needs interleaved vector dofs "
                                      "(dof = 3·node + component), as ElementVector numbers them")
        key = (nodes[:, None, :].astype(np.int64) * nn + nodes[None, :, :]).transpose(2, 0, 1)
        unique, p = np.unique(key.ravel(), return_inverse=True)      # p: (e, a, b) -> position
        start = np.searchsorted(unique // nn, np.arange(nn + 1))    # scalar indptr
        length = np.diff(start)
        col = unique % nn
        row = np.repeat(np.arange(nn), length)
        off = np.arange(unique.size) - start[row]                   # position within its row
        c = np.arange(3)
        # K: row 3i + c starts at 9 start_i + 3 c L_i; entry (j, d) at + 3 off + d
        self.indptr = np.empty(3 * nn + 1, dtype=np.int64)
        self.indptr[:-1] = (9 * start[:-1, None] + 3 * c[None, :] * length[:, None]).ravel()
        self.indptr[-1] = 9 * unique.size
        base = 9 * start[row] + 3 * off                               # (nnz_s,)
        pos = base[None, :, None] + 3 * (c[:, None] * length[row])[:, :, None] + c[None, None, :]
        self.indices = np.empty(9 * unique.size, dtype=np.int32)
        self.indices[pos.ravel()] = np.broadcast_to(3 * col[None, :, None] + c, pos.shape).ravel()
        # M: row 3i + c starts at 3 start_i + c L_i; entry j at + off
        self.mass_indptr = np.empty(3 * nn + 1, dtype=np.int64)
        self.mass_indptr[:-1] = (3 * start[:-1, None] + c[None, :] * length[:, None]).ravel()
        self.mass_indptr[-1] = 3 * unique.size
        mpos = (3 * start[row] + off)[None, :] + (c[:, None] * length[row])
        self.mass_indices = np.empty(3 * unique.size, dtype=np.int32)
        self.mass_indices[mpos.ravel()] = (3 * col[None, :] + c[:, None]).ravel()
        # element scatter: local (c, d, e, a, b) and (c, e, a, b)
        ia = np.broadcast_to(nodes.T[:, :, None], (ne, nloc, nloc))   # node of (e, a)
        pe, le = p.reshape(ne, nloc, nloc), length[ia]
        offe = pe - start[ia]
        self.scatter = (9 * start[ia] + 3 * offe)[None, None] + 3 * (c[:, None, None, None, None]
                        * le[None, None]) + c[None, :, None, None, None]
        self.scatter = self.scatter.ravel()
        self.mass_scatter = ((3 * start[ia] + offe)[None] + c[:, None, None, None] * le[None]).ravel()
        self.shape = (3 * nn, 3 * nn)

    def sum(self, local: np.ndarray, elements: np.ndarray | None = None) -> np.ndarray:
        """CSR data of the K pattern: Σ_e of element matrices (c, d, e, a, b) (of the triangles
        ``elements`` only, when given: ``local`` then holds those)."""
        scatter = self.scatter
        if elements is not None:
            nloc = local.shape[-1]
            scatter = scatter.reshape(3, 3, -1, nloc, nloc)[:, :, elements].ravel()
        return np.bincount(scatter, weights=local.ravel(), minlength=self.indices.size)

    def sum_mass(self, local: np.ndarray, elements: np.ndarray | None = None) -> np.ndarray:
        """CSR data of the M pattern: Σ_e of element matrices (c, e, a, b) (as :meth:`sum`)."""
        scatter = self.mass_scatter
        if elements is not None:
            nloc = local.shape[-1]
            scatter = scatter.reshape(3, -1, nloc, nloc)[:, elements].ravel()
        return np.bincount(scatter, weights=local.ravel(), minlength=self.mass_indices.size)

    def mass_data_of(self, A: sp.spmatrix) -> np.ndarray:
        """CSR data of the M pattern holding the entries of ``A`` (which must lie inside it)."""
        A = sp.coo_matrix(A)
        n = self.shape[0]
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(self.mass_indptr))
        keys = rows * n + self.mass_indices          # increasing: CSR rows, sorted columns
        want = A.row.astype(np.int64) * n + A.col
        pos = np.minimum(np.searchsorted(keys, want), keys.size - 1)
        if not np.array_equal(keys[pos], want):
            raise ValueError("entries outside the component-diagonal mass pattern")
        return np.bincount(pos, weights=A.data, minlength=keys.size)

    def matrix(self, data: np.ndarray, mass: bool = False) -> sp.csr_matrix:
        """A ``csr_matrix`` on the K (or M) pattern, sorted indices, no duplicates."""
        indices, indptr = (self.mass_indices, self.mass_indptr) if mass else (self.indices, self.indptr)
        A = sp.csr_matrix((data, indices, indptr), shape=self.shape)
        A.has_canonical_format = True
        return A


class FourierOperators:
    """K and M of every Fourier harmonic of one mesh and material, assembled once.

    The strain of harmonic n is ε_a + n ε_b (:func:`~cavityrom.fem.forms.strain_split`), so

        K(n) = s_n (K0 + n K1 + n² K2),   M(n) = s_n M1,   s_0 = 2, s_n = 1 (n >= 1),

    with K0, K1, K2, M1 assembled once with the θ-weight π (c_0 = 2π = 2·π). :meth:`system`
    returns the :class:`HarmonicSystem` of any n from these four matrices, all on one sparsity
    pattern (M on its component-diagonal part), so every harmonic, support and re-solve shares
    the mesh work. End masses (``geometry.end_mass_kg``, :mod:`cavityrom.fem.endmass`) add
    their face mass matrix (same θ-weight, so the same s_n) to M1, on the same pattern.

    Parameters
    ----------
    mesh : skfem.MeshTri2
        Second-order triangles, ``p[0] = r > 0``, ``p[1] = z`` (m).
    facets : dict
        Boundary name -> facet indices.
    material : MaterialConfig
    intorder : int
        Quadrature order (4: exact for the P2 stiffness up to the r and 1/r weights).
    end_mass_kg : (float, float)
        Lumped masses on the end faces ``end_left``, ``end_right`` (kg, >= 0).
    template : FourierOperators, optional
        The operators of a mesh with the same triangles (this mesh moved:
        :class:`cavityrom.geometry.morph.MeshMorph`): their sparsity patterns and dof sets are
        reused instead of built again.

    Examples
    --------
    >>> from cavityrom.config import default_config
    >>> from cavityrom.fem.tube import tube_mesh
    >>> mesh, facets = tube_mesh(0.039, 0.0028, 0.3, n_radial=1, n_axial=10)
    >>> material = default_config().material
    >>> ops = FourierOperators(mesh, facets, material)
    >>> from skfem import asm
    >>> from cavityrom.fem.forms import stiffness_form
    >>> K_ref = asm(stiffness_form(2, material.youngs_modulus_pa, material.poisson_ratio), ops.basis)
    >>> bool(abs(ops.system(2).K - K_ref).max() < 1e-12 * abs(K_ref).max())
    True
    """

    _pattern: _Pattern

    def __init__(self, mesh: skfem.MeshTri2, facets: dict[str, np.ndarray],
                 material: MaterialConfig, intorder: int = 4,
                 end_mass_kg: tuple[float, float] = (0.0, 0.0),
                 template: "FourierOperators | None" = None):
        _check_material(material)
        _check_mesh(mesh)
        self.mesh = mesh
        self.facets = {k: np.asarray(v) for k, v in facets.items()}
        self.material = material
        self.basis = harmonic_basis(mesh, intorder)
        self.intorder = intorder
        b = self.basis
        nodes, local_k, local_m, strain = _element_operators(b, material)
        #: eq. (1) of :mod:`cavityrom.fem.energy` at the same points: the frequencies' numerator
        self.strain_energy = strain
        # a moved mesh (same topology: cavityrom.geometry.morph) shares its template's patterns
        # and dof sets
        same = _same_triangles(template, mesh, intorder)
        self._pattern = template._pattern if template is not None and same \
            else _Pattern(nodes, np.array(b.split_indices()))
        self._K = tuple(self._pattern.sum(k) for k in local_k)
        self._M = self._pattern.sum_mass(local_m)
        self.end_mass_kg = check_end_mass(end_mass_kg)
        if any(self.end_mass_kg):   # θ-weight π, as M1 (harmonic 1 of the face form)
            face = end_mass_matrix(self.basis, self.facets, self.end_mass_kg, harmonic=1)
            self._M = self._M + self._pattern.mass_data_of(face)
        self._systems: dict[int, HarmonicSystem] = {}
        # dofs, slices and band maps: the same for every harmonic (and every moved mesh)
        self._dof_cache: dict = template._dof_cache if template is not None and same else {}

    @property
    def ndof(self) -> int:
        return int(self.basis.N)

    def stiffness(self, n: int) -> sp.csr_matrix:
        """K(n) = s_n (K0 + n K1 + n² K2) (N/m)."""
        n = check_harmonic(n)
        K0, K1, K2 = self._K
        if n == 0:
            # U_θ and (U_r, U_z) are uncoupled at n = 0: their blocks of K0 are exact zeros;
            # dropping them splits the graph, so the band of each family is narrower
            K = self._pattern.matrix(2.0 * K0).copy()   # own index arrays: the pattern is shared
            K.eliminate_zeros()
            return K
        return self._pattern.matrix(K0 + n * K1 + (n * n) * K2)

    def mass(self, n: int) -> sp.csr_matrix:
        """M(n) = s_n M1 (kg)."""
        n = check_harmonic(n)
        return self._pattern.matrix(2.0 * self._M if n == 0 else self._M.copy(), mass=True)

    def system(self, n: int) -> HarmonicSystem:
        """The :class:`HarmonicSystem` of harmonic ``n`` (built once per n, then reused)."""
        n = check_harmonic(n)
        if n not in self._systems:
            self._systems[n] = HarmonicSystem(harmonic=n, basis=self.basis, K=self.stiffness(n),
                                              M=self.mass(n), facets=self.facets,
                                              material=self.material, _dof_cache=self._dof_cache,
                                              strain_operator=self.strain_energy)
        return self._systems[n]


@dataclass
class GroupOperators:
    """K0, K1, K2 and M of a set of triangles, on the dofs those triangles touch.

    The parts of :class:`FourierOperators` that one group of elements contributes, so that the
    operators of a parametrised geometry can be summed group by group (a reduced-basis study
    moves some groups and not others: :mod:`cavityrom.rb.affine`).

    Attributes
    ----------
    dofs : (m,) int array
        The sorted dofs of the group (3 per scalar node).
    parts : tuple of csr_matrix
        K0, K1, K2 (N/m) and M1 (kg) on ``dofs`` × ``dofs``, θ-weight π as in FourierOperators.
    strain_energy : StrainEnergy
        The strain energy of the group's elements (:meth:`StrainEnergy.gram` of full-length
        vectors).
    """

    dofs: np.ndarray
    parts: tuple
    strain_energy: StrainEnergy
    _harmonics: dict = field(default_factory=dict, repr=False)

    def stiffness(self, n: int) -> sp.csr_matrix:
        """s_n (K0 + n K1 + n² K2) on :attr:`dofs` (N/m), formed once per n."""
        if ("K", n) not in self._harmonics:
            K0, K1, K2, _ = self.parts
            self._harmonics[("K", n)] = sp.csr_matrix(2.0 * K0 if n == 0 else K0 + n * K1 + (n * n) * K2)
        return self._harmonics[("K", n)]

    def mass(self, n: int) -> sp.csr_matrix:
        """s_n M1 on :attr:`dofs` (kg)."""
        return sp.csr_matrix((2.0 if n == 0 else 1.0) * self.parts[3])


def group_operators(mesh: skfem.MeshTri2, material: MaterialConfig,
                    groups: dict[str, np.ndarray], intorder: int = 4,
                    template: "FourierOperators | None" = None) -> dict[str, GroupOperators]:
    """The :class:`GroupOperators` of each group of triangles of ``mesh``.

    Parameters
    ----------
    mesh : skfem.MeshTri2
    material : MaterialConfig
    groups : dict
        Name -> triangle indices; together they may cover the mesh or part of it.
    intorder : int
        Quadrature order (as :class:`FourierOperators`).
    template : FourierOperators, optional
        Operators of a mesh with the same triangles, whose sparsity pattern is reused.

    Returns
    -------
    dict
        Name -> :class:`GroupOperators`; summed over a partition of the triangles, the parts are
        those of :class:`FourierOperators` without end masses.
    """
    _check_material(material)
    _check_mesh(mesh)
    if template is not None and _same_triangles(template, mesh, intorder):
        pattern = template._pattern
    else:
        whole = harmonic_basis(mesh, intorder)
        pattern = _Pattern(_scalar_fields(whole)[0], np.array(whole.split_indices()))
    out = {}
    for name, idx in groups.items():
        idx = np.asarray(idx, dtype=np.int64)
        b = Basis(mesh, ElementVector(ElementTriP2(), 3), intorder=intorder, elements=idx)
        nodes, local_k, local_m, strain = _element_operators(b, material)
        dofs = np.unique(3 * nodes[None] + np.arange(3)[:, None, None])
        whole_parts = [pattern.matrix(pattern.sum(k, idx)) for k in local_k]
        whole_parts.append(pattern.matrix(pattern.sum_mass(local_m, idx), mass=True))
        parts = tuple(sp.csr_matrix(A[dofs][:, dofs]) for A in whole_parts)
        out[name] = GroupOperators(dofs, parts, strain)
    return out


def _same_triangles(template: "FourierOperators | None", mesh: skfem.MeshTri2, intorder: int) -> bool:
    """``mesh`` has the triangles and quadrature of ``template`` (a moved mesh): its pattern and
    dof sets serve."""
    return template is not None and np.array_equal(template.mesh.t, mesh.t) \
        and intorder == template.intorder


def _element_operators(b: Basis, material: MaterialConfig) -> tuple:
    """The element arrays of the basis ``b`` (all its elements, or the subset it was built on):
    the scalar node of each local function (nloc, E), the local K0, K1, K2 (c, d, e, a, b), the
    local M1 (c, e, a, b) and the :class:`StrainEnergy` at the same points."""
    nodes, phi, dr, dz, r = _scalar_fields(b)
    G = scalar_grams(phi, dr, dz, r, b.dx)
    local_k = local_stiffness_parts(G, material.youngs_modulus_pa, material.poisson_ratio)
    local_m = local_mass(G, material.density_kg_m3)
    strain = StrainEnergy(nodes, phi, dr, dz, r, np.asarray(b.dx), material.youngs_modulus_pa,
                          material.poisson_ratio, ndof=b.N)
    return nodes, local_k, local_m, strain


def _scalar_fields(b: Basis) -> tuple[np.ndarray, ...]:
    """The scalar P2 functions behind a vector basis, at its quadrature points.

    Each local basis function of ``ElementVector(ElementTriP2(), 3)`` moves one component c by
    one scalar P2 function a; with scikit-fem's interleaved numbering its dof is
    3·(node of a) + c (checked here and by :class:`_Pattern`).

    Returns
    -------
    nodes : (nloc, E) int array
        Scalar node of each local function.
    phi, dr, dz : (nloc, E, Q) arrays
        Values and r, z derivatives.
    r : (E, Q) array
        Radius of the points.
    """
    fields = [b.basis[i][0] for i in range(b.Nbfun)]
    comp = np.array([int(np.argmax(np.abs(np.asarray(f)).sum(axis=(1, 2)))) for f in fields])
    local = [np.flatnonzero(comp == c) for c in range(3)]
    nodes = b.element_dofs[local[0]] // 3                              # (nloc, E) scalar nodes
    if not all(np.array_equal(b.element_dofs[local[c]], 3 * nodes + c) for c in range(3)):
        raise NotImplementedError("local dofs of ElementVector not ordered node by node")
    phi = np.stack([np.asarray(fields[i])[0] for i in local[0]])
    dr = np.stack([np.asarray(fields[i].grad[0, 0]) for i in local[0]])
    dz = np.stack([np.asarray(fields[i].grad[0, 1]) for i in local[0]])
    return nodes, phi, dr, dz, np.asarray(b.global_coordinates())[0]


def _check_mesh(mesh) -> None:
    if not isinstance(mesh, skfem.MeshTri2):
        raise InputError("mesh", f"must be a skfem.MeshTri2 (second-order triangles), got "
                                 f"{type(mesh).__name__}")
    if np.min(mesh.p[0]) <= 0:
        raise InputError("mesh", "all nodes need r > 0: the wall may not touch the axis "
                                 f"(min r = {np.min(mesh.p[0])!r} m)")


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
        Lumped masses on the end faces (``geometry.end_mass_kg``), kg, added to M
        (:func:`cavityrom.fem.endmass.end_mass_matrix`).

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
    return FourierOperators(mesh, facets, material, intorder, end_mass_kg=end_mass_kg).system(n)
