"""DOLFINx + SLEPc peer of cavityrom's Table 2 set (issue 14), run by its own interpreter.

This script is *not* part of the cavityrom package and does not import it: it runs in the
optional DOLFINx environment (Python 3.12, ``pip install dolfinx-solver-real meshio``), which
``bench/bench_modes.py`` starts as a subprocess with a job file::

    ~/.venvs/cavityrom-dolfinx/bin/python bench/dolfinx_peer.py job.json [--out result.json]

The job (JSON, written by ``bench_modes.py`` from cavityrom's own config and support table, so
nothing here repeats them):

``mesh``
    a Gmsh ``.msh`` of second-order triangles (triangle6) with line3 physical curves, as
    ``CavityMesh.save`` writes ``mesh.msh``; x = r, y = z in metres;
``youngs_modulus_pa``, ``poisson_ratio``, ``density_kg_m3``
    the material;
``harmonics``
    Fourier harmonics n (0 and 1 for Table 2);
``supports``
    ``{name: {"clamped": [boundary names], "rigid": {n: rigid-mode count}}}``;
``count``, ``repeat``, ``sigma``, ``tol``, ``solvers``, ``quadrature_degree``
    elastic modes per (support, harmonic), timed runs (median), the shift (rad²/s²), the SLEPc
    tolerance, the direct solvers of the shift-invert factor to time (each ``package[:ordering]``:
    ``mumps``, ``petsc:rcm`` = PETSc's own Cholesky after RCM, ``superlu_dist``) and the
    quadrature degree.

What it computes, in the idiom of DOLFINx:

- the mesh: ``dolfinx.mesh.create_mesh`` with the isoparametric P2 coordinate element (the
  curved triangle6 of the file; Gmsh node order permuted with ``perm_gmsh``), the named lines
  as facet tags (``distribute_entity_data`` + ``meshtags_from_entities``; ``mid`` is an
  interior line);
- the space: ``("Lagrange", 2, shape=(3,))``, components (U_r, U_z, U_θ);
- the forms, in UFL, of Fourier-harmonic axisymmetric elasticity (as in
  ``cavityrom.fem.forms``): u_r = U_r cos nθ, u_z = U_z cos nθ, u_θ = U_θ sin nθ,
  ε = (∂_r U_r, ∂_z U_z, (U_r + n U_θ)/r, ∂_z U_r + ∂_r U_z, ∂_z U_θ − n U_z/r,
  ∂_r U_θ − U_θ/r − n U_r/r), σ = λ tr ε I + 2μ ε (shears with μ),
  K = c_n ∫∫ σ(u):ε(v) r dr dz, M = c_n ρ ∫∫ u·v r dr dz, c_0 = 2π, c_n = π (n ≥ 1);
- per harmonic one ``assemble_matrix`` of K and of M (no boundary conditions), per support the
  free rows and columns (``Mat.createSubMatrix``: the clamped dofs removed, as
  ``skfem.condense`` does), and SLEPc Krylov-Schur, GHEP, shift-and-invert at σ with
  ``preonly`` + Cholesky of the chosen package, ``count`` + rigid eigenpairs nearest σ.

Timed separately (median of ``repeat``): assembly (K and M of every harmonic) and solves (the
sub-matrices, the factor and the eigen iteration of every (support, harmonic)); the JIT form
compilation and the mesh are timed once and not counted. Wall and process CPU seconds.
Output: one JSON object (stdout, or ``--out``); per solver the solve times and the frequencies
in Hz per ``"support/n"`` (the rigid modes reported as 0, as cavityrom does).

Serial by default; it also runs under ``mpiexec -n P`` (the mesh is read on rank 0 and
distributed; the free-dof index sets are the locally owned ones).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

# isort: split
import dolfinx_solver  # noqa: F401  (loads mpich's libmpi ahead of the bindings; must come first)

# isort: split
import basix.ufl
import dolfinx
import meshio
import numpy as np
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh
from dolfinx.fem.petsc import assemble_matrix
from dolfinx.io.utils import distribute_entity_data
from mpi4py import MPI
from petsc4py import PETSc
from slepc4py import SLEPc

COMM = MPI.COMM_WORLD


def _clock(fn):
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def read_mesh(path: str):
    """DOLFINx mesh (P2 geometry) and facet tags ``{name: facet indices}`` of a triangle6 .msh."""
    if COMM.rank == 0:
        m = meshio.read(path)
        names = {int(v[0]): k for k, v in m.field_data.items() if len(v) >= 2 and int(v[1]) == 1}
        triangles = np.vstack([c.data for c in m.cells if c.type == "triangle6"]).astype(np.int64)
        x = np.ascontiguousarray(m.points[:, :2], dtype=np.float64)
        lines, values = [], []
        for block, tags in zip(m.cells, m.cell_data["gmsh:physical"]):
            if block.type == "line3":
                lines.append(block.data.astype(np.int64))
                values.append(np.asarray(tags, dtype=np.int32))
        lines, values = np.vstack(lines), np.concatenate(values)
    else:
        names = None
        triangles = np.empty((0, 6), dtype=np.int64)
        x = np.empty((0, 2), dtype=np.float64)
        lines, values = np.empty((0, 3), dtype=np.int64), np.empty(0, dtype=np.int32)
    names = COMM.bcast(names, root=0)
    coord = ufl.Mesh(basix.ufl.element("Lagrange", "triangle", 2,
                                       basix.LagrangeVariant.equispaced, shape=(2,)))
    perm = dolfinx.cpp.io.perm_gmsh(dmesh.CellType.triangle, 6)
    domain = dmesh.create_mesh(COMM, triangles[:, perm], coord, x)
    perm_line = dolfinx.cpp.io.perm_gmsh(dmesh.CellType.interval, 3)
    entities, tags = distribute_entity_data(domain, 1, lines[:, perm_line], values)
    domain.topology.create_connectivity(1, 2)
    mt = dmesh.meshtags_from_entities(domain, 1, dolfinx.graph.adjacencylist(entities),
                                      tags.astype(np.int32))
    facets = {name: mt.find(tag) for tag, name in names.items()}
    return domain, facets


def harmonic_forms(V, n: int, E: float, nu: float, rho: float, degree: int):
    """UFL stiffness and mass of Fourier harmonic ``n`` (θ-integral c_n included)."""
    domain = V.mesh
    r = ufl.SpatialCoordinate(domain)[0]
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))
    c = 2 * math.pi if n == 0 else math.pi
    dx = ufl.Measure("dx", domain=domain, metadata={"quadrature_degree": degree})

    def strains(w):
        g = ufl.grad(w)   # g[i, j] = ∂U_i/∂x_j, x = (r, z); w = (U_r, U_z, U_θ)
        return (g[0, 0], g[1, 1], (w[0] + n * w[2]) / r, g[0, 1] + g[1, 0],
                g[2, 1] - n * w[1] / r, g[2, 0] - w[2] / r - n * w[0] / r)

    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    eu, ev = strains(u), strains(v)
    tr_u, tr_v = eu[0] + eu[1] + eu[2], ev[0] + ev[1] + ev[2]
    energy = (lam * tr_u * tr_v + 2 * mu * sum(eu[k] * ev[k] for k in range(3))
              + mu * sum(eu[k] * ev[k] for k in range(3, 6)))
    a = c * energy * r * dx
    m = c * rho * ufl.inner(u, v) * r * dx
    return a, m


def owned_free_dofs(V, facets: dict, clamped: list[str]) -> PETSc.IS:
    """Index set of the locally owned, unclamped (global, unrolled) dofs of ``V``."""
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    n_owned = imap.size_local
    blocks = [np.zeros(0, dtype=np.int32)]
    for name in clamped:
        blocks.append(fem.locate_dofs_topological(V, 1, facets[name]))
    cb = np.unique(np.concatenate(blocks))
    keep = np.ones(n_owned, dtype=bool)
    keep[cb[cb < n_owned]] = False
    start = imap.local_range[0]
    free_blocks = start + np.flatnonzero(keep)
    free = (bs * free_blocks[:, None] + np.arange(bs)).ravel().astype(PETSc.IntType)
    return PETSc.IS().createGeneral(free, comm=COMM)


def eigen_solve(K: PETSc.Mat, M: PETSc.Mat, k: int, sigma: float, tol: float, solver: str
                ) -> tuple[np.ndarray, int]:
    """The k eigenvalues of K x = λ M x nearest σ (SLEPc Krylov-Schur, shift-and-invert).

    ``solver`` is ``package[:ordering]``: the factor package of the shift-invert KSP
    (``mumps``, ``petsc``: Cholesky; ``superlu_dist``: LU) and, optionally, the fill-reducing
    ordering PETSc computes for it (``rcm``, ``nd``, ``amd``, ...; ``petsc`` only).
    """
    package, _, ordering = solver.partition(":")
    eps = SLEPc.EPS().create(COMM)
    eps.setOperators(K, M)
    eps.setProblemType(SLEPc.EPS.ProblemType.GHEP)
    eps.setDimensions(nev=k)
    eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
    eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
    eps.setTarget(sigma)
    eps.setTolerances(tol=tol, max_it=1000)
    st = eps.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    st.setShift(sigma)
    ksp = st.getKSP()
    ksp.setType(PETSc.KSP.Type.PREONLY)
    pc = ksp.getPC()
    pc.setType(PETSc.PC.Type.LU if package == "superlu_dist" else PETSc.PC.Type.CHOLESKY)
    pc.setFactorSolverType(package)
    if ordering:
        pc.setFactorOrdering(ord_type=ordering)
    eps.setFromOptions()   # PETSC_OPTIONS may override any of the above
    eps.solve()
    nconv = eps.getConverged()
    if nconv < k:
        raise RuntimeError(f"SLEPc converged {nconv} of {k} eigenpairs ({solver})")
    lam = np.sort(np.array([eps.getEigenvalue(i).real for i in range(nconv)]))[:k]
    its = eps.getIterationNumber()
    eps.destroy()
    return lam, its


def run(job: dict) -> dict:
    """Mesh, forms, then ``repeat`` x (assembly, and the solves with every solver of the job)."""
    (domain, facets), t_mesh, _ = _clock(lambda: read_mesh(job["mesh"]))
    V = fem.functionspace(domain, ("Lagrange", 2, (3,)))
    E, nu, rho = job["youngs_modulus_pa"], job["poisson_ratio"], job["density_kg_m3"]
    harmonics = [int(n) for n in job["harmonics"]]
    deg = int(job.get("quadrature_degree", 4))
    forms, t_jit, _ = _clock(lambda: {n: tuple(fem.form(f) for f in
                                               harmonic_forms(V, n, E, nu, rho, deg))
                                      for n in harmonics})
    sigma, tol, count = float(job["sigma"]), float(job["tol"]), int(job["count"])
    solvers = list(job["solvers"])
    free_is = {bc: (owned_free_dofs(V, facets, s["clamped"]) if s["clamped"] else None)
               for bc, s in job["supports"].items()}

    def assembly():
        mats = {}
        for n in harmonics:
            a, m = forms[n]
            K = assemble_matrix(a)
            K.assemble()
            M = assemble_matrix(m)
            M.assemble()
            for A in (K, M):
                A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
            mats[n] = (K, M)
        return mats

    def solves(mats, solver):
        out, its, each = {}, {}, {}
        for n in harmonics:
            K, M = mats[n]
            for bc, s in job["supports"].items():
                rigid = int(s["rigid"].get(str(n), 0))
                t = time.perf_counter()
                if free_is[bc] is None:
                    Kf, Mf = K, M
                else:
                    Kf = K.createSubMatrix(free_is[bc], free_is[bc])
                    Mf = M.createSubMatrix(free_is[bc], free_is[bc])
                    for A in (Kf, Mf):
                        A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
                lam, it = eigen_solve(Kf, Mf, count + rigid, sigma, tol, solver)
                if Kf is not K:
                    Kf.destroy()
                    Mf.destroy()
                f = np.sqrt(np.clip(lam, 0.0, None)) / (2 * math.pi)
                f[:rigid] = 0.0
                key = f"{bc}/{n}"
                out[key], its[key], each[key] = f.tolist(), it, time.perf_counter() - t
        return out, its, each

    asm_runs, solve_runs = [], {s: [] for s in solvers}
    for _ in range(int(job["repeat"])):
        mats, ta, ca = _clock(assembly)
        asm_runs.append((ta, ca))
        for solver in solvers:
            (freqs, its, each), ts, cs = _clock(lambda: solves(mats, solver))
            solve_runs[solver].append((ts, cs, freqs, its, each))
        for K, M in mats.values():
            K.destroy()
            M.destroy()

    def med(rows, i):
        return statistics.median(r[i] for r in rows)

    return {
        "dolfinx": dolfinx.__version__,
        "petsc": ".".join(map(str, PETSc.Sys.getVersion())),
        "slepc": ".".join(map(str, SLEPc.Sys.getVersion())),
        "mpi_size": COMM.size, "tol": tol, "sigma": sigma, "quadrature_degree": deg,
        "cells": domain.topology.index_map(2).size_global,
        "unknowns_per_harmonic": V.dofmap.index_map.size_global * V.dofmap.index_map_bs,
        "mesh_s": t_mesh, "jit_s": t_jit, "repeat": len(asm_runs),
        "assembly_s": med(asm_runs, 0), "assembly_cpu_s": med(asm_runs, 1),
        "solvers": {s: {"solves_s": med(rows, 0), "solves_cpu_s": med(rows, 1),
                        "frequencies_hz": rows[0][2], "iterations": rows[0][3],
                        "solve_s": rows[0][4]}
                    for s, rows in solve_runs.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("job", help="job JSON (see the module docstring)")
    parser.add_argument("--out", help="write the result JSON here (default: stdout)")
    args = parser.parse_args()
    with open(args.job, encoding="utf-8") as fh:
        job = json.load(fh)
    result = run(job)
    if COMM.rank == 0:
        text = json.dumps(result, allow_nan=False)
        if args.out:
            with open(args.out, "w", encoding="utf-8") as fh:
                fh.write(text)
        else:
            sys.stdout.write(text + "\n")


if __name__ == "__main__":
    main()
