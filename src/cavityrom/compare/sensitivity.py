"""Sensitivity of the first modes of each family to the unknowns of the paper's model.

For a parameter p and a mode frequency f, the logarithmic sensitivity

    S = d(ln f) / d(ln p) ≈ [ln f(p e^h) − ln f(p e^−h)] / (2h)

(central difference in ln p, relative step h) says by how many percent f moves per percent of
p. It is computed on the full FE model (geometry → Gmsh mesh → scikit-fem modes) for the wall
thickness, Young's modulus, the density and the beam-pipe length (both pipes scaled together).
A reader who sees a model-paper difference of Δ = ln(f_paper / f_model) can read off the change
of p that alone would close it, Δ / S.

For a homogeneous linear-elastic body f ∝ sqrt(E/ρ) at fixed Poisson ratio, so S_E = +1/2 and
S_ρ = −1/2 exactly: a free check of the machinery (see the tests). With an end spring or end
masses they differ; E and ρ are taken from the eigenvalue derivative on the computed modes
(:func:`derivative_sensitivity`), the central difference staying the check in the tests.

The mode of a family is tracked across the perturbation as "the lowest mode of that family and
harmonic" of the support, which holds as long as the step does not reorder modes of one family.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..config import Config
from ..errors import InputError

if TYPE_CHECKING:
    from ..stage import ConfigPart

__all__ = [
    "SENSITIVITY_PARAMETERS",
    "SensitivityRow",
    "check_step",
    "perturbed_config",
    "first_of_each_family",
    "derivative_sensitivity",
    "DERIVATIVE_PARAMETERS",
    "sensitivity_table",
    "solve_config_modes",
]

logger = logging.getLogger(__name__)

#: parameter name -> (config key it scales, unit of the value shown)
SENSITIVITY_PARAMETERS: dict[str, tuple[str, str]] = {
    "wall_thickness": ("geometry.wall_thickness_mm", "mm"),
    "youngs_modulus": ("material.youngs_modulus_gpa", "GPa"),
    "density": ("material.density_kg_m3", "kg/m^3"),
    "beam_pipe_length": ("geometry.beam_pipe_length_mm", "mm"),
}

_FAMILY_HARMONIC = {"longitudinal": 0, "torsional": 0, "bending": 1}


@dataclass(frozen=True)
class SensitivityRow:
    """d(ln f)/d(ln p) of one mode for one parameter (one row of ``sensitivity.csv``)."""

    support: str
    family: str
    harmonic: int
    index: int
    frequency_hz: float
    parameter: str
    value: float
    unit: str
    sensitivity: float

    CSV_COLUMNS = (
        "support", "family", "harmonic", "index", "frequency_hz", "parameter", "value", "unit",
        "sensitivity",
    )


def check_step(step: float, parameter: str = "sensitivity.step") -> float:
    """The relative step h in ln p, checked: 0 < h <= 0.3 (else :class:`InputError`)."""
    if not 0 < step <= 0.3:
        raise InputError(parameter, f"must lie in (0, 0.3], got {step}")
    return float(step)


def _check_parameter(parameter: str) -> None:
    if parameter not in SENSITIVITY_PARAMETERS:
        raise InputError(
            "sensitivity.parameters",
            f"unknown parameter {parameter!r}; allowed: {', '.join(SENSITIVITY_PARAMETERS)}",
        )


def perturbed_config(config: Config, parameter: str, factor: float) -> Config:
    """``config`` with ``parameter`` (a key of :data:`SENSITIVITY_PARAMETERS`) times ``factor``."""
    _check_parameter(parameter)
    g, m = config.geometry, config.material
    if parameter == "wall_thickness":
        return config.replace(geometry=dataclasses.replace(g, wall_thickness_mm=g.wall_thickness_mm * factor))
    if parameter == "youngs_modulus":
        return config.replace(material=dataclasses.replace(m, youngs_modulus_gpa=m.youngs_modulus_gpa * factor))
    if parameter == "density":
        return config.replace(material=dataclasses.replace(m, density_kg_m3=m.density_kg_m3 * factor))
    lengths = tuple(v * factor for v in g.beam_pipe_length_mm)
    return config.replace(geometry=dataclasses.replace(g, beam_pipe_length_mm=lengths))


def parameter_value(config: Config, parameter: str) -> float:
    """The value the sensitivity refers to (for the pipe length: the mean of the two pipes)."""
    g, m = config.geometry, config.material
    return {
        "wall_thickness": g.wall_thickness_mm,
        "youngs_modulus": m.youngs_modulus_gpa,
        "density": m.density_kg_m3,
        "beam_pipe_length": 0.5 * sum(g.beam_pipe_length_mm),
    }[parameter]


def solve_config_modes(
    config: Config,
    harmonics: Sequence[int],
    supports: Sequence[str],
    count: int | dict[int, int],
    size_mm: float | None = None,
    mesh_cache: dict | None = None,
):
    """Geometry → Gmsh mesh → :func:`cavityrom.fem.compute_modes` for one configuration.

    ``count`` may be a dict harmonic -> elastic modes (one ``compute_modes`` call per harmonic);
    ``mesh_cache`` (a dict) reuses the mesh of an identical geometry (E and ρ perturbations).
    Returns an object with a ``modes`` list (a :class:`~cavityrom.fem.ModalResult` for one count).
    """
    from types import SimpleNamespace

    from ..fem import compute_modes
    from ..fem.modal import assemble_operators
    from ..fem.springs import model_spring
    from ..geometry import build_geometry, mesh_geometry

    size = config.mesh.size_mm if size_mm is None else size_mm
    key = (repr(config.geometry), size)
    if mesh_cache is not None and key in mesh_cache:
        mesh, facets = mesh_cache[key]
    else:
        mesh, facets = mesh_geometry(build_geometry(config.geometry), size).to_skfem()
        if mesh_cache is not None:
            mesh_cache[key] = (mesh, facets)
    model = {"end_mass_kg": tuple(config.geometry.end_mass_kg),
             "end_spring_n_per_m": model_spring(config)}
    if not isinstance(count, dict):
        return compute_modes(mesh, facets, config.material, list(harmonics), list(supports), count,
                             **model)
    # one assembly and one support plan serve every harmonic's call
    operators = assemble_operators(mesh, facets, config.material, model["end_mass_kg"])
    modes = []
    for n in harmonics:
        modes += compute_modes(mesh, facets, config.material, [n], list(supports), count[n],
                               operators=operators, **model).modes
    return SimpleNamespace(modes=modes)


#: parameters whose sensitivity is an eigenvalue derivative on the base modes (no re-solve):
#: E scales the elastic stiffness and ρ the distributed mass exactly
DERIVATIVE_PARAMETERS = ("youngs_modulus", "density")


def _has_operators(base) -> bool:
    return callable(getattr(base, "system", None)) and callable(getattr(base, "shape", None))


def derivative_sensitivity(base, mode, parameter: str,
                           end_mass_kg: tuple[float, float] = (0.0, 0.0)) -> float:
    """d ln f / d ln p of ``mode`` for E or ρ from the eigenvalue derivative, no re-solve.

    For a mass-normalised φ (φᵀMφ = 1), dλ = φᵀ(dK − λ dM)φ and d ln f = dλ / (2λ). The
    elastic stiffness is proportional to E (an end spring is not) and the distributed mass to ρ
    (lumped end masses are not), so

        d ln f / d ln E = φᵀ K_el φ / (2λ),    d ln f / d ln ρ = −φᵀ M_ρ φ / 2,

    exactly +1/2 and −1/2 for a homogeneous body without end spring or end masses.

    Parameters
    ----------
    base : ModalResult
        The modes (with their assembled systems, :meth:`~cavityrom.fem.ModalResult.system`).
    mode : Mode
        An elastic mode of ``base``.
    parameter : {"youngs_modulus", "density"}
    end_mass_kg : (float, float)
        The lumped end masses in ``base``'s mass matrix (``geometry.end_mass_kg``), kg.

    Returns
    -------
    float
    """
    from ..fem.endmass import end_mass_matrix

    system = base.system(mode.harmonic)
    phi = base.shape(mode).astype(float)
    lam = (2 * math.pi * mode.frequency_hz) ** 2
    if parameter == "youngs_modulus":
        return float(phi @ (system.K @ phi)) / (2 * lam)
    if parameter != "density":
        raise InputError("sensitivity.parameters", f"{parameter!r} has no eigenvalue derivative; "
                                                   f"allowed: {', '.join(DERIVATIVE_PARAMETERS)}")
    M_rho = system.M
    if any(end_mass_kg):
        M_rho = M_rho - end_mass_matrix(system.basis, system.facets, end_mass_kg, system.harmonic)
    return -float(phi @ (M_rho @ phi)) / 2


def first_of_each_family(
    modes: Iterable[Any], supports: Sequence[str], families: Sequence[str]
) -> dict[tuple[str, str], Any]:
    """The lowest mode of each (support, family) among ``modes`` (families absent are skipped)."""
    out: dict[tuple[str, str], Any] = {}
    for m in sorted(modes, key=lambda m: (m.harmonic, m.frequency_hz)):
        key = (m.bc, m.family)
        if m.bc in supports and m.family in families and key not in out:
            if m.family in _FAMILY_HARMONIC and m.harmonic != _FAMILY_HARMONIC[m.family]:
                continue
            out[key] = m
    return out


def sensitivity_table(
    config: Config | ConfigPart,
    supports: Sequence[str] = ("free-free", "fixed-free", "mid-fixed", "fixed-fixed"),
    parameters: Sequence[str] = tuple(SENSITIVITY_PARAMETERS),
    families: Sequence[str] = ("longitudinal", "torsional", "bending"),
    step: float = 0.05,
    size_mm: float | None = None,
    base=None,
    solver: Callable[..., Any] | None = None,
) -> list[SensitivityRow]:
    """d(ln f)/d(ln p) of the first mode of each family, each support, by central differences.

    Parameters
    ----------
    config : Config
        The model (geometry, material, mesh size).
    supports, parameters, families : sequences of str
        What to tabulate; ``parameters`` are keys of :data:`SENSITIVITY_PARAMETERS`; families
        ``longitudinal`` and ``torsional`` live in harmonic 0, ``bending`` in harmonic 1.
    step : float
        Relative step h in ln p (p → p e^{±h}); 0 < h <= 0.3.
    size_mm : float, optional
        Mesh size of the re-solves (default ``config.mesh.size_mm``). The log-derivative is
        insensitive to the discretisation error, which largely cancels in the difference
        (TESLA cavity: 2.8 mm and 1.4 mm agree to 0.002, 4.2 mm and 1.4 mm to 0.01), so a
        coarser mesh than that of the modes is a fair saving.
    base : ModalResult, optional
        Modes of ``config`` already computed (any mesh size): they name the first mode of each
        family and the frequency shown, and save the base solve.
    solver : callable, optional
        Replacement for :func:`solve_config_modes` (same signature), e.g. for tests.

    Returns
    -------
    list of SensitivityRow
        One row per (support, family, parameter); NaN where the mode could not be tracked or
        the parameter is zero (no beam pipes).

    Notes
    -----
    E and ρ come from the eigenvalue derivative on ``base`` when it carries its operators (a
    :class:`~cavityrom.fem.ModalResult`, :func:`derivative_sensitivity`), without a re-solve;
    every other parameter costs two full solves (two re-meshes for the geometric ones);
    progress is reported per solve.
    """
    check_step(step)
    for p in parameters:
        _check_parameter(p)
    for fam in families:
        if fam not in _FAMILY_HARMONIC:
            raise InputError("sensitivity.families", f"unknown family {fam!r}; allowed: {', '.join(_FAMILY_HARMONIC)}")
    solve = solve_config_modes if solver is None else solver
    harmonics = sorted({_FAMILY_HARMONIC[f] for f in families})
    cache: dict = {}
    if base is None:
        logger.info("sensitivity: base solve")
        base = solve(config, harmonics, list(supports), max(8, config.modes.count), size_mm, cache)
    firsts = first_of_each_family(base.modes, supports, families)
    # per harmonic: enough modes to reach every tracked mode again, with a margin for reordering
    # (index counts from 1, rigid modes included, so it bounds the elastic count from above)
    count = {n: max([m.index for m in firsts.values() if m.harmonic == n], default=1) + 3
             for n in harmonics}
    rows: list[SensitivityRow] = []
    exact = set(DERIVATIVE_PARAMETERS) & set(parameters) if _has_operators(base) else set()
    masses = tuple(config.geometry.end_mass_kg)
    total = 2 * len(set(parameters) - exact)
    k = 0
    for p in parameters:
        value = parameter_value(config, p)
        key, unit = SENSITIVITY_PARAMETERS[p]
        if p in exact:
            logger.info(f"sensitivity: {key} from the eigenvalue derivative (no re-solve)")
            rows += [SensitivityRow(bc, fam, m.harmonic, m.index, m.frequency_hz, p, value, unit,
                                    derivative_sensitivity(base, m, p, masses))
                     for (bc, fam), m in firsts.items()]
            continue
        if value == 0:
            logger.info(f"sensitivity: {p} is 0, skipped")
            rows += [SensitivityRow(bc, fam, m.harmonic, m.index, m.frequency_hz, p, value, unit, math.nan)
                     for (bc, fam), m in firsts.items()]
            continue
        tracked = []
        for sign in (+1, -1):
            k += 1
            logger.info(f"sensitivity: solve {k}/{total}: {key} x exp({sign * step:+.3f})")
            res = solve(perturbed_config(config, p, math.exp(sign * step)), harmonics,
                        list(supports), count, size_mm, cache)
            tracked.append(first_of_each_family(res.modes, supports, families))
        plus, minus = tracked
        for (bc, fam), m in firsts.items():
            if (bc, fam) in plus and (bc, fam) in minus:
                s = (math.log(plus[bc, fam].frequency_hz) - math.log(minus[bc, fam].frequency_hz)) / (2 * step)
            else:
                s = math.nan
            rows.append(SensitivityRow(bc, fam, m.harmonic, m.index, m.frequency_hz, p, value, unit, s))
    rows.sort(key=lambda r: (list(supports).index(r.support), list(families).index(r.family),
                             list(parameters).index(r.parameter)))
    return rows
