"""The whole modal analysis: assemble once per harmonic, solve every support, classify."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import skfem

from .._progress import progress, step
from ..config import MaterialConfig
from ..errors import InputError
from .classify import classify, effective_axial_mass, energy_shares, multiplicity
from .eigen import solve_modes
from .result import ModalResult, Mode
from .springs import with_end_spring
from .supports import check_count, check_harmonic, check_support
from .system import COMPONENTS, HarmonicSystem, assemble

__all__ = ["compute_modes", "modes_of"]


def modes_of(system: HarmonicSystem, bc: str, count: int, **solver) -> tuple[list[Mode], np.ndarray]:
    """Solve one (harmonic, support) pair and describe its modes.

    Returns the :class:`Mode` rows (rigid first) and the (ndof, k) shapes.
    """
    n = system.harmonic
    sol = solve_modes(system, bc, count, **solver)
    shares = energy_shares(system, sol.shapes)
    meff = effective_axial_mass(system, sol.shapes) if n == 0 else [None] * len(shares)
    rows = []
    for i, (f, rigid, share, m_eff, res) in enumerate(
            zip(sol.frequencies_hz, sol.rigid, shares, meff, sol.residuals)):
        share_d = {c: float(s) for c, s in zip(COMPONENTS, share)}
        rows.append(Mode(
            bc=bc, harmonic=n, index=i + 1, frequency_hz=float(f),
            family=classify(n, bool(rigid), share_d), multiplicity=multiplicity(n),
            energy_share=share_d,
            effective_axial_mass_kg=None if m_eff is None else float(m_eff),
            residual=float(res)))
    return rows, sol.shapes


def compute_modes(
    mesh: skfem.MeshTri2,
    facets: dict[str, np.ndarray],
    material: MaterialConfig,
    harmonics: Iterable[int],
    supports: Sequence[str],
    count: int,
    config: dict | None = None,
    end_spring_n_per_m: float | None = None,
) -> ModalResult:
    """Modes of every harmonic and support; K and M assembled once per harmonic.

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
    end_spring_n_per_m : float, optional
        Elastic end support: an axial spring instead of the end clamp of ``fixed-free`` (right
        end) and ``fixed-fixed`` (left end) at n = 0 (:mod:`cavityrom.fem.springs`).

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
    modes: list[Mode] = []
    shapes: dict[tuple[str, int], np.ndarray] = {}
    by_support: dict[str, list[Mode]] = {bc: [] for bc in supports}
    systems: dict[int, HarmonicSystem] = {}
    for n in dict.fromkeys(harmonics):
        with step(f"assembling harmonic n = {n}"):
            system = assemble(mesh, facets, material, n)
        systems[n] = system
        ndof = system.ndof
        progress(f"harmonic n = {n}: {ndof} unknowns")
        for bc in supports:
            with step(f"eigen solve n = {n}, {bc}, {count} elastic modes"):
                solved = system if end_spring_n_per_m is None else with_end_spring(system, bc, end_spring_n_per_m)
                rows, X = modes_of(solved, bc, count)
            by_support[bc].extend(rows)
            shapes[(bc, n)] = X
    for bc in supports:
        modes.extend(by_support[bc])
    info = dict(config or {})
    info["fe_mesh"] = {"triangles": int(mesh.t.shape[1]), "unknowns_per_harmonic": ndof}
    return ModalResult(modes=modes, config=info, shapes=shapes, systems=systems)
