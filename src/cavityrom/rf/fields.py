"""One TM0 mode on its P2 mesh: exact evaluation of H_phi, E_r, E_z anywhere, on the wall and axis.

From H = H_phi (real amplitude) the electric field of a TM0 mode is (Maxwell-Ampère, time
factor exp(iωt))

    E_r = -(1/(iωε0)) ∂H/∂z,        E_z = (1/(iωε0)) (1/r) ∂(rH)/∂r = (1/(iωε0)) (∂H/∂r + H/r),

90° out of phase with H; :class:`ModeField` returns the real amplitudes ``-∂zH/(ωε0)`` and
``(∂rH + H/r)/(ωε0)`` (the factor -i dropped). On the axis ``(1/r)∂(rH)/∂r -> 2 ∂H/∂r``.

Values come from the P2 field itself (the element that holds each point, its isoparametric
inverse map and the basis gradients), so a later stage reading ``fields.npz`` evaluates exactly
what this stage computed. On the wall and the axis the mesh's own boundary facets are used
(Gauss points placed on the reference edges of the boundary elements): they lie on the
discrete boundary.

Examples
--------
>>> from cavityrom.rf.mesh import mesh_vacuum, pillbox_contour
>>> from cavityrom.rf.solve import solve_tm0
>>> modes = solve_tm0(mesh_vacuum(pillbox_contour(100.0, 50.0), 10.0, 10.0), count=1)
>>> f = ModeField.from_modes(modes, 0)
>>> H, Er, Ez = f.evaluate(np.array([[0.05, 0.025]]))   # TM010: E_z only, no E_r
>>> bool(abs(Er[0]) < 1e-3 * abs(Ez[0]))
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .._io import NPZ_ERRORS, atomic_path
from ..errors import InputError
from ..geometry.contour import gauss_legendre
from ..geometry.mesh import CavityMesh, triangle6_shape_functions
from .solve import EPS0, INTORDER, TM0Modes

__all__ = ["ModeField", "WallFields", "AxisField", "FIELDS_SCHEMA"]

FIELDS_SCHEMA = "cavityrom.rf.fields/1"
#: Gauss points per boundary facet (wall and axis profiles, surface integrals): exact to degree 9
FACET_INTORDER = 5


class WallFields(NamedTuple):
    """Fields at the quadrature points of the wall facets, ordered along the contour.

    ``s`` arc length from the left end of the contour (m), ``r``, ``z`` (m), ``E`` = |E| (V/m),
    ``H`` = |H_phi| (A/m) in the mode's units, ``ds`` quadrature weight (m) of each point.
    """

    s: np.ndarray
    r: np.ndarray
    z: np.ndarray
    E: np.ndarray
    H: np.ndarray
    ds: np.ndarray


class AxisField(NamedTuple):
    """On-axis E_z (V/m, real amplitude) at the axis-facet quadrature points, ascending z."""

    z: np.ndarray
    Ez: np.ndarray
    dz: np.ndarray


@dataclass
class ModeField:
    """A TM0 mode: its mesh (triangle6, [r, z] in m) and H_phi at every mesh node.

    Attributes
    ----------
    mesh : CavityMesh
        Vacuum mesh with boundaries ``axis``, ``wall`` (and ``end_left``, ``end_right``).
    H_nodes : (n_nodes,) array
        H_phi at the mesh nodes (corners and mid-side nodes: the P2 dofs), A/m.
    frequency_hz : float
    end_closure : str
    """

    mesh: CavityMesh
    H_nodes: np.ndarray
    frequency_hz: float
    end_closure: str = "electric"
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_modes(cls, modes: TM0Modes, index: int, scale: float = 1.0) -> "ModeField":
        """Mode ``index`` of ``modes`` with H multiplied by ``scale``."""
        # one cache (bases, dof map) for all the modes of one solve
        cache = modes.__dict__.setdefault("_field_cache", {"sk": (modes.skmesh, modes.facets, modes.basis)})
        obj = cls(modes.mesh, np.zeros(modes.mesh.n_nodes), float(modes.frequencies_hz[index]),
                  modes.end_closure, cache)
        obj.H_nodes = scale * modes.H[obj._node_dof, index]
        return obj

    @property
    def _skfem(self):
        if "sk" not in self._cache:
            from skfem import Basis, ElementTriP2

            skmesh, facets = self.mesh.to_skfem()
            self._cache["sk"] = (skmesh, facets, Basis(skmesh, ElementTriP2(), intorder=INTORDER))
        return self._cache["sk"]

    @property
    def basis(self):
        return self._skfem[2]

    @property
    def _node_dof(self) -> np.ndarray:
        """P2 dof index of every mesh node (matched by position: dof locations are the nodes)."""
        if "node_dof" in self._cache:
            return self._cache["node_dof"]
        d, idx = cKDTree(self.basis.doflocs.T).query(self.mesh.nodes)
        scale = float(np.abs(self.mesh.nodes).max())
        if d.max() > 1e-9 * scale or np.unique(idx).size != idx.size:
            raise InputError("fields.npz", "mesh nodes do not match the P2 dofs")
        self._cache["node_dof"] = idx
        return idx

    @property
    def dofs(self) -> np.ndarray:
        """H as a P2 dof vector of :attr:`basis`."""
        x = np.zeros(self.basis.N)
        x[self._node_dof] = self.H_nodes
        return x

    @property
    def omega(self) -> float:
        return 2 * np.pi * self.frequency_hz

    # ------------------------------------------------------------------ evaluation
    def locate(self, points: np.ndarray, candidates: int = 12, strict: bool = True):
        """Element holding each point and the point's reference coordinates in it.

        Newton's method on the isoparametric map x(ξ, η) = Σ N_k(ξ, η) x_k of the triangle6
        elements nearest (by centroid) to each point; the first one whose (ξ, η) lies inside the
        reference triangle (to 1e-9) is taken.

        With ``strict=False`` a third array says which points lie inside, instead of raising;
        a point outside gets the element it lies least outside of (its map extrapolated).

        Raises
        ------
        ValueError
            A point outside the mesh (``strict``).
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        tri, X = self.mesh.triangles, self.mesh.nodes
        if "tree" not in self._cache:
            self._cache["tree"] = cKDTree(X[tri].mean(axis=1))
        k = min(candidates, tri.shape[0])
        _, cand = self._cache["tree"].query(pts, k=k)
        cand = cand.reshape(pts.shape[0], k)
        P = X[tri[cand]]                      # (n, k, 6, 2)
        xi = np.full(cand.shape, 1 / 3)
        eta = np.full(cand.shape, 1 / 3)
        for _ in range(30):
            N, dNx, dNy = triangle6_shape_functions(xi, eta)   # (6, n, k)
            F = np.einsum("jnk,nkjd->nkd", N, P) - pts[:, None, :]
            a = np.einsum("jnk,nkj->nk", dNx, P[..., 0])
            b = np.einsum("jnk,nkj->nk", dNy, P[..., 0])
            c = np.einsum("jnk,nkj->nk", dNx, P[..., 1])
            d = np.einsum("jnk,nkj->nk", dNy, P[..., 1])
            det = a * d - b * c
            dxi = (d * F[..., 0] - b * F[..., 1]) / det
            deta = (-c * F[..., 0] + a * F[..., 1]) / det
            xi, eta = np.clip(xi - dxi, -2, 3), np.clip(eta - deta, -2, 3)
            if np.max(np.abs(dxi) + np.abs(deta)) < 1e-14:
                break
        tol = 1e-9
        inside = (xi >= -tol) & (eta >= -tol) & (xi + eta <= 1 + tol)
        if not strict:  # the candidate the point lies least outside of (extrapolated there)
            out = np.maximum.reduce([-xi, -eta, xi + eta - 1, np.zeros_like(xi)])
            j = np.argmin(out, axis=1)
            rows = np.arange(pts.shape[0])
            return cand[rows, j], np.column_stack([xi[rows, j], eta[rows, j]]), out[rows, j] <= tol
        if not inside.any(axis=1).all():
            bad = pts[~inside.any(axis=1)][0]
            raise ValueError(f"point (r, z) = ({bad[0]:.6g}, {bad[1]:.6g}) m lies outside the mesh")
        j = np.argmax(inside, axis=1)
        rows = np.arange(pts.shape[0])
        return cand[rows, j], np.column_stack([xi[rows, j], eta[rows, j]])

    def probes(self, points: np.ndarray, strict: bool = True,
               located: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
        """Matrices giving H, ∂H/∂r, ∂H/∂z at ``points`` (K, 2) [r, z] in m from nodal values.

        Exact evaluation of the P2 isoparametric field: shape functions and their gradients
        through the inverse Jacobian of the element that holds the point. A point on a curved
        wall may fall just outside the discrete boundary: move it inwards by a micrometre, or
        pass ``strict=False`` to extrapolate the nearest element's polynomial to it.
        ``located``: the (element, reference coordinates) of the points from :meth:`locate`,
        when already known.
        """
        elem, ref = self.locate(points, strict=strict)[:2] if located is None else located
        N, dNx, dNy = triangle6_shape_functions(ref[:, 0], ref[:, 1])   # (6, n)
        P = self.mesh.nodes[self.mesh.triangles[elem]]                    # (n, 6, 2)
        a = np.einsum("jn,nj->n", dNx, P[..., 0])
        b = np.einsum("jn,nj->n", dNy, P[..., 0])
        c = np.einsum("jn,nj->n", dNx, P[..., 1])
        d = np.einsum("jn,nj->n", dNy, P[..., 1])
        det = a * d - b * c
        # grad = J^-T (dN/dxi, dN/deta) with J = [[a, b], [c, d]] = d(r, z)/d(xi, eta)
        dr = (d * dNx - c * dNy) / det
        dz = (-b * dNx + a * dNy) / det
        n = ref.shape[0]
        rows = np.repeat(np.arange(n), 6)
        cols = self.mesh.triangles[elem].ravel()
        shape = (n, self.mesh.n_nodes)
        return tuple(sp.csr_matrix((v.T.ravel(), (rows, cols)), shape=shape) for v in (N, dr, dz))

    def evaluate(self, points: np.ndarray, located: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """H_phi (A/m), E_r and E_z (V/m, real amplitudes) at ``points`` (K, 2) [r, z] in m
        (``located`` as in :meth:`probes`)."""
        P, Dr, Dz = self.probes(points, located=located)
        H, hr, hz = P @ self.H_nodes, Dr @ self.H_nodes, Dz @ self.H_nodes
        r = np.asarray(points, dtype=float)[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ez = np.where(r > 0, hr + H / r, 2 * hr)
        return H, -hz / (self.omega * EPS0), ez / (self.omega * EPS0)

    def _edge_bases(self, name: str) -> list:
        """Per local edge index j: (CellBasis on the elements whose edge j is a facet of
        ``name``, quadrature weights along the edge times |dx/dt|).

        The quadrature points are placed on the reference edge directly, so no inverse of the
        curved element map is needed (skfem's FacetBasis Newton inverse can fail on curved P2
        elements).
        """
        from skfem import Basis, ElementTriP2

        key = ("edges", name)
        if key not in self._cache:
            skmesh, facets, _ = self._skfem
            f = np.asarray(facets[name])
            elem = skmesh.f2t[0, f]
            local = np.argmax(skmesh.t2f[:, elem] == f[None, :], axis=0)
            t, w = gauss_legendre(FACET_INTORDER)
            ref = {0: (np.array([t, 0 * t]), np.array([1.0, 0.0])),   # corners 0-1
                   1: (np.array([1 - t, t]), np.array([-1.0, 1.0])),  # corners 1-2
                   2: (np.array([0 * t, t]), np.array([0.0, 1.0]))}   # corners 0-2
            out = []
            for j, (X, d) in ref.items():
                sel = elem[local == j]
                if sel.size == 0:
                    continue
                b = Basis(skmesh, ElementTriP2(), elements=sel, quadrature=(X, w))
                DF = b.mapping.DF(X, tind=sel)  # (2, 2, nel, nq)
                speed = np.hypot(DF[0, 0] * d[0] + DF[0, 1] * d[1], DF[1, 0] * d[0] + DF[1, 1] * d[1])
                out.append((b, speed * w[None, :]))
            self._cache[key] = out
        return self._cache[key]

    def _boundary_values(self, name: str) -> tuple[np.ndarray, ...]:
        """r, z, H, ∂H/∂r, ∂H/∂z and ds at the quadrature points of the facets of ``name``."""
        parts = []
        for b, ds in self._edge_bases(name):
            g = b.interpolate(self.dofs)
            x = np.asarray(b.global_coordinates())
            parts.append((x[0].ravel(), x[1].ravel(), np.asarray(g).ravel(), g.grad[0].ravel(),
                          g.grad[1].ravel(), ds.ravel()))
        return tuple(np.concatenate(c) for c in zip(*parts))

    def wall_fields(self, contour_mm: list | None = None) -> WallFields:
        """|E| and |H| at the wall facets' quadrature points, ordered by arc length.

        ``contour_mm``: the exact contour segments (mm); arc length is measured along it (the
        nearest point of a dense sample); without it, along the polyline of the points.
        """
        r, z, H, hr, hz, ds = self._boundary_values("wall")
        with np.errstate(divide="ignore", invalid="ignore"):
            ez = np.where(r > 0, hr + H / np.where(r > 0, r, 1.0), 2 * hr)
        E = np.hypot(hz, ez) / (self.omega * EPS0)
        pts = np.column_stack([r, z])
        if contour_mm:
            u = np.linspace(0.0, 1.0, 2001)
            samples, arc = [], []
            s0 = 0.0
            for seg in contour_mm:
                p = seg.point(u) * 1e-3
                seg_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
                samples.append(p)
                arc.append(s0 + seg_s)
                s0 += seg_s[-1]
            _, j = cKDTree(np.vstack(samples)).query(pts)
            s = np.concatenate(arc)[j]
        else:
            order0 = np.lexsort((r, z))
            s = np.empty_like(z)
            s[order0] = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts[order0], axis=0), axis=1))])
        order = np.argsort(s, kind="stable")
        return WallFields(s[order], r[order], z[order], E[order], np.abs(H[order]), ds[order])

    def axis_field(self) -> AxisField:
        """E_z(0, z) = 2 ∂H/∂r / (ωε0) at the axis facets' quadrature points, ascending z."""
        _, z, _, hr, _, dz = self._boundary_values("axis")
        ez = 2 * hr / (self.omega * EPS0)
        order = np.argsort(z, kind="stable")
        return AxisField(z[order], ez[order], dz[order])

    def node_fields(self) -> tuple[np.ndarray, np.ndarray]:
        """|E| and |H| at the mesh nodes (|E| averaged over the elements sharing a node)."""
        from skfem import Basis, ElementTriP2

        basis = self.basis
        ref = np.array([[0.0, 1.0, 0.0, 0.5, 0.5, 0.0], [0.0, 0.0, 1.0, 0.0, 0.5, 0.5]])
        # gmsh triangle6 node order (corners, then mid-sides of 0-1, 1-2, 2-0) in reference coords
        nb = Basis(basis.mesh, ElementTriP2(), quadrature=(ref, np.ones(6) / 6.0))
        g = nb.interpolate(self.dofs)
        xq = nb.mapping.F(ref)  # (2, nel, 6)
        r = xq[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ez = np.where(r > 0, g.grad[0] + np.asarray(g) / np.where(r > 0, r, 1.0), 2 * g.grad[0])
        Eel = np.hypot(g.grad[1], ez) / (self.omega * EPS0)
        # map the element's local points to mesh nodes by position
        tree = cKDTree(self.mesh.nodes)
        _, nodes = tree.query(np.column_stack([xq[0].ravel(), xq[1].ravel()]))
        E = np.bincount(nodes, weights=Eel.ravel(), minlength=self.mesh.n_nodes)
        n = np.bincount(nodes, minlength=self.mesh.n_nodes)
        return E / np.maximum(n, 1), np.abs(self.H_nodes)

    # ------------------------------------------------------------------ integrals
    def volume_h2(self) -> float:
        """∫ |H|² dV = 2π ∫ H² r dA over the vacuum (m³ (A/m)²)."""
        from skfem import Functional

        @Functional
        def h2r(w):
            return w["h"] ** 2 * w.x[0]

        return float(2 * np.pi * h2r.assemble(self.basis, h=self.basis.interpolate(self.dofs)))

    def wall_h2(self) -> float:
        """∫ |H|² dS = 2π ∫ H² r ds over the metal wall (m² (A/m)²)."""
        r, _, H, _, _, ds = self._boundary_values("wall")
        return float(2 * np.pi * np.sum(H**2 * r * ds))

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path, **extra: np.ndarray) -> Path:
        """Write ``fields.npz``: nodes, triangle6, boundary lines, H at the nodes, frequency."""
        arrays = {
            "schema": np.array(FIELDS_SCHEMA),
            "nodes_m": self.mesh.nodes,
            "triangles": self.mesh.triangles,
            "H_phi_a_per_m": self.H_nodes,
            "frequency_hz": np.array(self.frequency_hz),
            "end_closure": np.array(self.end_closure),
            "mesh_size_mm": np.array(self.mesh.size_mm),
        }
        arrays.update({f"boundary_{k}": v for k, v in self.mesh.boundaries.items()})
        arrays.update(extra)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> "ModeField":
        """Read a ``fields.npz`` written by :meth:`save`."""
        path = Path(path)
        if not path.is_file():
            raise InputError(str(path), "no such file")
        try:
            with np.load(path, allow_pickle=False) as d:
                if str(d["schema"]) != FIELDS_SCHEMA:
                    raise InputError(str(path), f"is not a {FIELDS_SCHEMA} file")
                bnd = {k[len("boundary_"):]: d[k] for k in d.files if k.startswith("boundary_")}
                mesh = CavityMesh(d["nodes_m"], d["triangles"], bnd, float(d["mesh_size_mm"]))
                return cls(mesh, d["H_phi_a_per_m"], float(d["frequency_hz"]), str(d["end_closure"]))
        except NPZ_ERRORS as exc:
            raise InputError(str(path), f"cannot be read as {FIELDS_SCHEMA}: {exc}") from None

    def save_vtu(self, path: str | Path) -> Path:
        """ParaView file: the triangle6 mesh with H_phi, |E| and |H| at the nodes."""
        import meshio

        E, H = self.node_fields()
        pts = np.column_stack([self.mesh.nodes, np.zeros(self.mesh.n_nodes)])
        m = meshio.Mesh(pts, [("triangle6", self.mesh.triangles)],
                        point_data={"H_phi": self.H_nodes, "abs_E": E, "abs_H": H})
        with atomic_path(path) as tmp:
            meshio.write(tmp, m, file_format="vtu")
        return Path(path)
