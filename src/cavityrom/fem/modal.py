"""The whole modal analysis: assemble once per mesh, solve every (harmonic, support), classify.

The (harmonic, support) solves are independent and their heavy parts (banded Cholesky, sparse
products, BLAS) run without the GIL, so they share a thread pool on the available cores, with
BLAS itself single-threaded (no oversubscription on a loaded or many-core machine).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Sequence

import numpy as np
import skfem

from .._progress import timed
from ..config import MaterialConfig
from ..errors import InputError
from ..executor import available_cores, current, thread_map
from ..linalg import single_threaded_blas
from .classify import classify, effective_axial_mass, energy_shares, multiplicity
from .eigen import plan_support, solve_modes
from .result import ModalResult, Mode
from .springs import with_end_spring
from .supports import check_count, check_harmonic, check_support
from .system import COMPONENTS, FourierOperators, HarmonicSystem

__all__ = ["compute_modes", "assemble_operators", "modes_of", "describe_modes", "mode_rows",
           "available_cores"]

logger = logging.getLogger(__name__)


def modes_of(system: HarmonicSystem, bc: str, count: int, **solver) -> tuple[list[Mode], np.ndarray]:
    """Solve one (harmonic, support) pair and describe its modes.

    Returns the :class:`Mode` rows (rigid first) and the (ndof, k) shapes.
    """
    sol = solve_modes(system, bc, count, **solver)
    return describe_modes(system, bc, sol), sol.shapes


def describe_modes(system: HarmonicSystem, bc: str, sol) -> list[Mode]:
    """The :class:`Mode` rows of an :class:`~cavityrom.fem.eigen.EigenSolution` of one pair (its
    families, energy shares and effective masses), rigid modes first as solved."""
    n = system.harmonic
    shares = energy_shares(system, sol.shapes)
    meff = effective_axial_mass(system, sol.shapes) if n == 0 else None
    return mode_rows(bc, n, sol.frequencies_hz, sol.rigid, shares, meff, sol.residuals)


def mode_rows(bc: str, n: int, frequencies_hz, rigid, shares, meff, residuals) -> list[Mode]:
    """:class:`Mode` rows from the quantities of one pair's modes: frequencies (Hz), rigidity,
    kinetic-energy shares (k, 3) in (r, z, θ), effective axial masses (kg; None for n >= 1)
    and residuals; the family follows from them (:func:`~cavityrom.fem.classify.classify`)."""
    if meff is None:
        meff = [None] * len(shares)
    rows = []
    for i, (f, rigid, share, m_eff, res) in enumerate(
            zip(frequencies_hz, rigid, shares, meff, residuals)):
        share_d = {c: float(s) for c, s in zip(COMPONENTS, share)}
        rows.append(Mode(
            bc=bc, harmonic=n, index=i + 1, frequency_hz=float(f),
            family=classify(n, bool(rigid), share_d), multiplicity=multiplicity(n),
            energy_share=share_d,
            effective_axial_mass_kg=None if m_eff is None else float(m_eff),
            residual=float(res)))
    return rows


def assemble_operators(mesh: skfem.MeshTri2, facets: dict[str, np.ndarray],
                       material: MaterialConfig,
                       end_mass_kg: tuple[float, float] | None = None) -> FourierOperators:
    """K0, K1, K2 and M of every harmonic of one mesh and material (logged with its time), for
    :func:`compute_modes` to share between calls."""
    with timed(logger, "assembling K0, K1, K2 and M (every harmonic)"):
        return FourierOperators(mesh, facets, material, end_mass_kg=end_mass_kg or (0.0, 0.0))


def compute_modes(
    mesh: skfem.MeshTri2,
    facets: dict[str, np.ndarray],
    material: MaterialConfig,
    harmonics: Iterable[int],
    supports: Sequence[str],
    count: int,
    config: dict | None = None,
    operators: FourierOperators | None = None,
    workers: int | None = None,
    end_mass_kg: tuple[float, float] | None = None,
    end_spring_n_per_m: float | None = None,
) -> ModalResult:
    """Modes of every harmonic and support; K and M assembled once for all harmonics.

    Parameters
    ----------
    mesh, facets
        r-z mesh (``p[0] = r``, ``p[1] = z``) and named facets.
    material : MaterialConfig
    harmonics : iterable of int
        Fourier harmonics n >= 0.
    supports : sequence of str
        Support names (``free-free``, ``fixed-free``, ``mid-fixed``, ``fixed-fixed``).
    count : int
        Elastic modes per harmonic and support.
    config : dict, optional
        Stored in the result (the run's configuration, ``Config.to_dict()``); the FE mesh facts
        (``triangles``, ``unknowns_per_harmonic``) are added under ``"fe_mesh"``.
    operators : FourierOperators, optional
        K0, K1, K2, M of this mesh and material, when already assembled (else built here).
    workers : int, optional
        Threads for the (harmonic, support) solves (default: the run's executor's
        :attr:`~cavityrom.executor.Executor.threads`, 1 when serial, at most one per pair). The
        results do not depend on it.
    end_mass_kg : (float, float), optional
        Lumped masses on the end faces (``geometry.end_mass_kg``), kg, added to M
        (:mod:`cavityrom.fem.endmass`); default none. Given ``operators`` carry their own
        (a different value here is refused).
    end_spring_n_per_m : float, optional
        Elastic end support: an axial spring instead of the end clamp of ``fixed-free`` (right
        end) and ``fixed-fixed`` (left end) at n = 0 (:mod:`cavityrom.fem.springs`). The result
        keeps the plain systems (``ModalResult.systems``); the spring is added per solve.

    Returns
    -------
    ModalResult

    Examples
    --------
    >>> from cavityrom.config import default_config
    >>> from cavityrom.fem import tube_mesh
    >>> mesh, facets = tube_mesh(0.039, 0.0028, 0.5, n_radial=1, n_axial=40)
    >>> res = compute_modes(mesh, facets, default_config().material, [0], ["fixed-free"], 2)
    >>> [m.family for m in res.modes]
    ['torsional', 'longitudinal']
    """
    harmonics = [check_harmonic(n, "harmonics") for n in harmonics]
    supports = [check_support(bc, "bc") for bc in supports]
    if not harmonics:
        raise InputError("harmonics", "must list at least one harmonic n >= 0")
    if not supports:
        raise InputError("bc", "must list at least one support")
    count = check_count(count)
    if operators is None:
        operators = assemble_operators(mesh, facets, material, end_mass_kg)
    elif end_mass_kg is not None and tuple(operators.end_mass_kg) != tuple(map(float, end_mass_kg)):
        raise InputError("end_mass_kg", f"the given operators carry end masses "
                                        f"{list(operators.end_mass_kg)} kg, not {list(end_mass_kg)}")
    harmonics = list(dict.fromkeys(harmonics))
    systems = {n: operators.system(n) for n in harmonics}
    ndof = operators.ndof
    logger.info("harmonics %s: %d unknowns each", ", ".join(map(str, harmonics)), ndof)
    first = systems[harmonics[0]]
    first.component_dofs  # noqa: B018 - fill the shared caches before the threads read them
    for bc in supports:
        plan_support(first, bc)
    tasks = [(n, bc) for n in harmonics for bc in supports]
    solved = {task: systems[task[0]] for task in tasks}
    if end_spring_n_per_m is not None:  # built here, not in the threads (each has its own cache)
        solved = {(n, bc): with_end_spring(systems[n], bc, end_spring_n_per_m) for n, bc in tasks}

    def solve(task):
        t = time.perf_counter()
        rows, X = modes_of(solved[task], task[1], count)
        return rows, X, time.perf_counter() - t

    workers = min(len(tasks), current().threads) if workers is None else max(1, int(workers))
    with timed(logger, f"eigen solves: {len(tasks)} (harmonic, support) pairs, {count} elastic "
               f"modes, {workers} threads"), single_threaded_blas():
        results = thread_map(solve, tasks, workers)
    modes: list[Mode] = []
    shapes: dict[tuple[str, int], np.ndarray] = {}
    by_support: dict[str, list[Mode]] = {bc: [] for bc in supports}
    for (n, bc), (rows, X, elapsed) in zip(tasks, results):
        logger.info("eigen solve n = %d, %s: %.2f s", n, bc, elapsed)
        by_support[bc].extend(rows)
        shapes[(bc, n)] = X
    for bc in supports:
        modes.extend(by_support[bc])
    info = dict(config or {})
    info["fe_mesh"] = {"triangles": int(mesh.t.shape[1]), "unknowns_per_harmonic": ndof}
    return ModalResult(modes=modes, config=info, shapes=shapes, systems=systems,
                       operators=operators)
