"""Build the modal ROM of the longitudinal modes from the n = 0 FE model (paper eqs. 18-38).

For mass-normalised FE modes φ_i (φᵀMφ = 1): m_i = 1, k_i = ω_i², b_i = φ_iᵀ f (eq. 24 with the
FE virtual work of the tuner, :func:`~cavityrom.rom.boundary.actuator_load_vector`) and
c_i = s φ_i (eq. 29, :func:`~cavityrom.rom.boundary.sensor_row`). Sensor normalisation rescales
each mode to unit end displacement, φ̃_i = φ_i / c_i: c̃ = [1 ... 1] as in eq. 30, m̃_i = 1/c_i²
(kg), b̃_i = b_i / c_i (N of modal force per N of tuner force).

Static correction (residual flexibility): the omitted modes respond quasi-statically below their
resonances, so they add a constant d = s K⁻¹ f − Σ_kept c_i b_i / k_i to y/u (one static solve;
for free-free K⁻¹ is the flexibility with the rigid modes projected out, see
:func:`~cavityrom.rom.boundary.static_response`). With it the ROM's gain at ω = 0 equals the
full model's exactly.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from .._progress import timed
from .._version import __version__
from ..config import ROM_KEEP_CHOICES
from ..errors import InputError, SolverError
from .boundary import actuator_load_vector, face_load_vector, mid_plane_z, sensor_row, static_response
from .model import ModalROM, check_rom_bc
from .selection import classify_n0, find_pairs, half_of, rotate_degenerate

__all__ = ["build_rom", "KEEP_CHOICES", "COUPLING_RTOL", "n0_modes", "elastic_modes_below"]

logger = logging.getLogger(__name__)

#: which longitudinal modes a ROM keeps: all, or only those the tuner drives and/or the sensor sees
KEEP_CHOICES = ROM_KEEP_CHOICES
#: |b_i| (|c_i|) below this fraction of the largest counts as not driven (not observed)
COUPLING_RTOL = 1e-6


def _check_args(system, bc, modes, fmax_hz, damping_ratio, normalisation, keep):
    check_rom_bc(bc, "rom.bc")
    if getattr(system, "harmonic", None) != 0:
        raise InputError("system", "the ROM needs the harmonic n = 0 system (axial tuner force)")
    if (modes is None) == (fmax_hz is None):
        raise InputError("rom.modes", "give exactly one of modes (a count) or fmax_hz (a bound)")
    if modes is not None and (isinstance(modes, bool) or int(modes) != modes or modes <= 0):
        raise InputError("rom.modes", f"must be an integer > 0, got {modes!r}")
    if fmax_hz is not None and not (np.isfinite(fmax_hz) and fmax_hz > 0):
        raise InputError("rom.fmax_hz", f"must be > 0 Hz, got {fmax_hz!r}")
    z = np.atleast_1d(np.asarray(damping_ratio, dtype=float))
    if not np.all(np.isfinite(z)) or np.any(z < 0) or np.any(z >= 1):
        raise InputError("rom.damping_ratio", f"must lie in [0, 1), got {damping_ratio!r}")
    if normalisation not in ("mass", "sensor"):
        raise InputError("rom.normalisation", f"must be 'mass' or 'sensor', got {normalisation!r}")
    if keep not in KEEP_CHOICES:
        raise InputError("rom.keep", f"must be one of {', '.join(KEEP_CHOICES)}, got {keep!r}")


def _from_result(result, bc: str):
    """(frequencies_hz, shapes, rigid) of support ``bc`` at n = 0 from an EigenSolution or ModalResult."""
    if result is None:
        return None
    if hasattr(result, "rigid") and hasattr(result, "shapes") and not isinstance(result.shapes, dict):
        return np.asarray(result.frequencies_hz), np.asarray(result.shapes), np.asarray(result.rigid)
    shapes = result.shapes.get((bc, 0))
    if shapes is None:
        raise InputError("result", f"the modal result holds no n = 0 modes for {bc!r}")
    ms = result.select(bc=bc, harmonic=0)
    freqs = np.array([m.frequency_hz for m in ms], dtype=float)
    rigid = np.array([m.family == "rigid" for m in ms])
    return freqs, np.asarray(shapes), rigid


def elastic_modes_below(system, bc: str, frequency_hz: float) -> int:
    """Number of elastic modes of ``bc`` below ``frequency_hz``, from one factorisation (no eigensolve).

    Sylvester's law of inertia: with M positive definite, K − σM has as many negative eigenvalues
    as K φ = λ M φ has eigenvalues λ < σ = (2π f)². SuperLU in symmetric mode with diagonal
    pivoting (the factorisation :func:`cavityrom.fem.solve_modes` uses) gives U = D Lᵀ, so the
    count is that of the negative entries of diag(U); the rigid modes (λ = 0) are subtracted.
    An off-diagonal pivot would spoil the count, which is why :func:`n0_modes` still checks the
    solve it sizes with it.

    Examples
    --------
    >>> from cavityrom.config import default_config
    >>> from cavityrom.fem import assemble, solve_modes, tube_mesh
    >>> mesh, facets = tube_mesh(0.039, 0.0028, 1.0, n_radial=1, n_axial=60)
    >>> system = assemble(mesh, facets, default_config().material, harmonic=0)
    >>> f = solve_modes(system, "fixed-free", 4).frequencies_hz
    >>> elastic_modes_below(system, "fixed-free", 0.5 * (f[2] + f[3]))
    3
    """
    from ..fem import rigid_mode_count

    free = system.free_dofs(bc)
    K, M = system.K[free][:, free], system.M[free][:, free]
    for shift in (1.0, 1 + 1e-6):  # exactly on an eigenvalue K − σM is singular: count just above
        sigma = (2 * np.pi * float(frequency_hz) * shift) ** 2
        try:
            lu = splu(sp.csc_matrix(K - sigma * M), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True})
            break
        except RuntimeError as exc:
            error = exc
    else:
        raise SolverError(f"n = 0, {bc}: K - sigma M cannot be factorised at {frequency_hz:g} Hz "
                          f"({error})")
    n_below = int(np.count_nonzero(lu.U.diagonal() < 0))
    return max(n_below - rigid_mode_count(bc, 0), 0)


def n0_modes(system, bc: str, result=None, need_modes: int | None = None,
             need_fmax_hz: float | None = None, count: int = 12):
    """n = 0 modes of ``bc`` covering ``need_modes`` longitudinal modes or all up to ``need_fmax_hz``.

    Uses ``result`` if it is enough; otherwise solves with :func:`cavityrom.fem.solve_modes`:
    for ``need_fmax_hz`` with the exact count from :func:`elastic_modes_below` (one solve), for
    ``need_modes`` starting from ``count`` and raising it from what the last solve reached.
    """
    from ..fem import solve_modes

    got = _from_result(result, bc)
    counted = False
    while True:
        if got is not None:
            freqs, shapes, rigid = got
            fam = [m["family"] for m in classify_n0(system, shapes, rigid)]
            n_long = sum(f == "longitudinal" for f in fam)
            enough = (need_modes is not None and n_long >= need_modes) or (
                need_fmax_hz is not None and freqs.max() > need_fmax_hz)
            if enough or count > system.free_dofs(bc).size // 4:
                return freqs, shapes, rigid
            n_el = shapes.shape[1] - int(rigid.sum())
            # modes of a slender body grow about linearly with frequency (and in number per family)
            if need_fmax_hz is not None:
                est = n_el * need_fmax_hz / max(freqs.max(), 1e-300)
            else:
                est = n_el * need_modes / max(n_long, 1)
            count = max(int(1.3 * est) + 4, n_el + 8)
        if need_fmax_hz is not None and not counted:
            # a few modes beyond the bound, so that the solve reaches past it
            count, counted = elastic_modes_below(system, bc, need_fmax_hz) + 4, True
        with timed(logger, f"n = 0 modes, {bc}: solving {count}"):
            sol = solve_modes(system, bc, count)
        got = sol.frequencies_hz, sol.shapes, sol.rigid


def build_rom(
    system,
    result=None,
    bc: str = "mid-fixed",
    modes: int | None = None,
    fmax_hz: float | None = None,
    damping_ratio: float | np.ndarray = 0.01,
    normalisation: str = "mass",
    static_correction: bool = True,
    keep: str = "driven-observed",
    source: dict[str, Any] | None = None,
    detuning: np.ndarray | None = None,
    lorentz_load: np.ndarray | None = None,
    pressure_load: np.ndarray | None = None,
    driven_by: str = "tuner",
) -> ModalROM:
    """Modal ROM of the longitudinal n = 0 modes of ``bc`` (paper eqs. 18-38, plus damping).

    Parameters
    ----------
    system : HarmonicSystem
        The n = 0 system (K, M, basis, facets) from :func:`cavityrom.fem.assemble`.
    result : ModalResult or EigenSolution, optional
        Modes already computed; solved here (more if needed) when missing or too few.
    bc : str
        ``free-free``, ``fixed-free`` or ``mid-fixed`` (``fixed-fixed`` is refused).
    modes, fmax_hz
        Exactly one: the number of longitudinal modes kept, or keep all up to ``fmax_hz``.
    damping_ratio : float or array
        Modal damping ratio ζ (one value or one per kept mode); 0 reproduces the paper.
    normalisation : {"mass", "sensor"}
        M = I, or c = [1 ... 1] (eq. 30; refused when a kept mode has no sensor displacement).
    static_correction : bool
        Add the residual flexibility of the omitted modes as a feedthrough (m/N).
    keep : {"all", "driven", "observed", "driven-observed"}
        Longitudinal modes kept: all, or only those with b_i != 0 and/or c_i != 0 (relative
        :data:`COUPLING_RTOL`). The default keeps the modes the end actuator *and* the end sensor
        reach, a minimal realisation of y/u; the others add nothing to y/u and are listed in
        ``source["excluded_modes"]`` with the reason (e.g. the right-half mid-fixed modes).
    source : dict, optional
        Extra provenance (config, mesh) stored in the ROM.

    detuning : (ndof,) array, optional
        Slater's vector g of the detuning stage (Hz per m of each n = 0 dof): adds the detuning
        row ``c_det_i = gᵀφ_i`` (in the chosen normalisation) and its static correction.
    lorentz_load, pressure_load : (ndof,) arrays, optional
        The detuning stage's wall loads (N per (MV/m)², N per mbar): add the inputs
        ``b_lorentz_i = φ_iᵀ f_L`` and ``b_pressure_i = φ_iᵀ f_p`` (``cavityrom.rom/3``) and their
        static residuals on both output rows. A free-free body takes them balanced by inertia
        relief (:func:`cavityrom.fem.supports.balanced_load`; the modal forces are unchanged).
    driven_by : {"tuner", "any"}
        What "driven" means for ``keep``: by the tuner alone, or by any input (tuner, Lorentz
        or helium pressure: the plant of the LLRF stage, where the Lorentz force drives modes
        the tuner does not).

    Returns
    -------
    ModalROM
        ``mode_info`` per mode: FE index, energy shares, effective axial mass, end motion,
        driven/observed, half and pair partner (mid-fixed).

    Examples
    --------
    >>> from cavityrom.config import default_config
    >>> from cavityrom.fem import assemble, tube_mesh
    >>> mesh, facets = tube_mesh(0.039, 0.0028, 1.0, n_radial=1, n_axial=60)
    >>> system = assemble(mesh, facets, default_config().material, harmonic=0)
    >>> rom = build_rom(system, bc="fixed-free", modes=2, normalisation="sensor")
    >>> rom.c, rom.n_modes
    (array([1., 1.]), 2)
    """
    _check_args(system, bc, modes, fmax_hz, damping_ratio, normalisation, keep)
    need = None if modes is None else 2 * int(modes) + 2
    freqs, shapes, rigid = n0_modes(system, bc, result, need_modes=need,
                                    need_fmax_hz=None if fmax_hz is None else 1.05 * fmax_hz)
    f_load = actuator_load_vector(system, bc)
    s_row = sensor_row(system)
    s_right = face_load_vector(system, "end_right")
    info_all = classify_n0(system, shapes, rigid)
    idx_long = np.array([i for i, m in enumerate(info_all) if m["family"] == "longitudinal"], dtype=int)
    if idx_long.size == 0:
        raise InputError("rom", f"no longitudinal n = 0 mode found for {bc!r}")

    f_long, X, clusters = rotate_degenerate(freqs[idx_long], shapes[:, idx_long], f_load)
    b_all = X.T @ f_load
    c_all = X.T @ s_row
    right_all = X.T @ s_right
    bmax, cmax = np.abs(b_all).max(), np.abs(c_all).max()
    driven = np.abs(b_all) > COUPLING_RTOL * bmax
    observed = np.abs(c_all) > COUPLING_RTOL * cmax
    # sign: left end moves +z (c > 0) when observed, else b > 0
    sign = np.where(observed, np.sign(c_all), np.where(driven, np.sign(b_all), 1.0))
    sign[sign == 0] = 1.0
    X, b_all, c_all, right_all = X * sign, b_all * sign, c_all * sign, right_all * sign
    det_all = None if detuning is None else X.T @ np.asarray(detuning, dtype=float)
    if (lorentz_load is None) != (pressure_load is None):
        raise InputError("lorentz_load", "give the Lorentz and the helium-pressure loads together")
    if driven_by not in ("tuner", "any"):
        raise InputError("driven_by", f"must be 'tuner' or 'any', got {driven_by!r}")
    loads: list[np.ndarray] | None = None
    if lorentz_load is not None and pressure_load is not None:
        from ..fem.supports import balanced_load

        loads = [balanced_load(system, f) if bc == "free-free" else np.asarray(f, dtype=float)
                 for f in (lorentz_load, pressure_load)]
        load_all = [X.T @ f for f in loads]
        if driven_by == "any":
            for v in load_all:
                driven = driven | (np.abs(v) > COUPLING_RTOL * max(np.abs(v).max(), 1e-300))

    halves = ["both"] * f_long.size
    pairs: list[tuple[int, int]] = []
    if bc == "mid-fixed":
        halves = half_of(system, X, mid_plane_z(system))
        pairs = find_pairs(f_long, halves, clusters)
    partner = {i: j for i, j in pairs} | {j: i for i, j in pairs}

    def end_motion(k):
        yl, yr = c_all[k], right_all[k]
        scale = max(abs(yl), abs(yr))
        if scale < COUPLING_RTOL * max(cmax, np.abs(right_all).max()):
            return "none"
        if abs(yl) < 1e-3 * scale or abs(yr) < 1e-3 * scale:
            return "left only" if abs(yl) > abs(yr) else "right only"
        return "opposite (squeeze)" if yl * yr < 0 else "same direction"

    wanted = {"all": np.ones_like(driven), "driven": driven, "observed": observed,
              "driven-observed": driven & observed}[keep]
    order = np.flatnonzero(wanted)
    if modes is not None:
        if order.size < modes:
            raise InputError("rom.modes", f"only {order.size} longitudinal modes ({keep}) found for "
                                          f"{bc!r} in the computed range; ask fewer")
        chosen = order[: int(modes)]
    else:
        chosen = order[f_long[order] <= fmax_hz]
        if chosen.size == 0:
            raise InputError("rom.fmax_hz", f"no longitudinal mode ({keep}) of {bc!r} below "
                                            f"{fmax_hz:g} Hz (first at {f_long[order[0]]:.1f} Hz)")
    f_top = f_long[chosen].max()

    mode_info = []
    for k in chosen:
        fe = int(idx_long[k])
        entry = {
            "fe_index": fe, "frequency_hz": float(f_long[k]),
            "family": "longitudinal", "selection": info_all[fe]["reason"],
            "energy_share": info_all[fe]["energy_share"],
            "effective_axial_mass_kg": info_all[fe]["effective_axial_mass_kg"],
            "end_motion": end_motion(k), "driven": bool(driven[k]), "observed": bool(observed[k]),
            "b_relative": float(abs(b_all[k]) / bmax), "c_relative": float(abs(c_all[k]) / cmax),
        }
        if bc == "mid-fixed":
            entry["half"] = halves[k]
            if k in partner:
                j = partner[k]
                entry["pair"] = {"partner_frequency_hz": float(f_long[j]),
                                 "split_relative": float(abs(f_long[j] - f_long[k]) / f_long[k]),
                                 "partner_half": halves[j], "partner_b_relative": float(abs(b_all[j]) / bmax),
                                 "partner_c_relative": float(abs(c_all[j]) / cmax),
                                 "partner_in_rom": bool(j in set(chosen.tolist()))}
        if any(k in g for g in clusters):
            entry["degenerate_cluster_rotated"] = True
        mode_info.append(entry)

    excluded = []
    chosen_set = set(chosen.tolist())
    for i, m in enumerate(info_all):
        if freqs[i] > f_top * (1 + 1e-9):
            continue
        if m["family"] != "longitudinal":
            excluded.append({"fe_index": i, "frequency_hz": float(freqs[i]), "reason": m["reason"]})
    for k in range(f_long.size):
        if k in chosen_set or f_long[k] > f_top:
            continue
        why = []
        if not driven[k]:
            why.append(f"not driven by the tuner (|b| = {abs(b_all[k]) / bmax:.1e} of the largest)")
        if not observed[k]:
            why.append(f"not seen by the left-end sensor (|c| = {abs(c_all[k]) / cmax:.1e} of the largest)")
        excluded.append({"fe_index": int(idx_long[k]), "frequency_hz": float(f_long[k]),
                         "reason": f"longitudinal, {'; '.join(why)} (keep = {keep!r})",
                         "half": halves[k], "end_motion": end_motion(k)})
    excluded.sort(key=lambda e: e["frequency_hz"])

    omega = 2 * np.pi * f_long[chosen]
    b, c = b_all[chosen], c_all[chosen]
    c_det = None if det_all is None else det_all[chosen]
    b_loads = None if loads is None else [v[chosen] for v in load_all]
    mass = np.ones(chosen.size)
    if normalisation == "sensor":
        bad = np.flatnonzero(~observed[chosen])
        if bad.size:
            raise InputError("rom.normalisation",
                             f"'sensor' needs every mode to move the left end face, but the mode at "
                             f"{f_long[chosen][bad[0]]:.2f} Hz has no sensor displacement "
                             f"(|c| = {abs(c[bad[0]]) / cmax:.1e} of the largest); use "
                             "normalisation = 'mass' or keep = 'observed' / 'driven-observed'")
        if c_det is not None:
            c_det = c_det / c
        if b_loads is not None:
            b_loads = [v / c for v in b_loads]
        mass, b, c = 1 / c**2, b / c, np.ones(chosen.size)
    zeta = np.atleast_1d(np.asarray(damping_ratio, dtype=float))
    if zeta.size not in (1, chosen.size):
        raise InputError("rom.damping_ratio", f"must be one value or {chosen.size} (one per kept mode), "
                                              f"got {zeta.size}")
    zeta = np.broadcast_to(zeta, chosen.shape)
    k_modal = omega**2 * mass
    x_static = static_response(system, bc, f_load)
    full_static = float(s_row @ x_static)
    kept_static = float(np.sum(c * b / k_modal))
    feedthrough = full_static - kept_static if static_correction else 0.0
    det_feedthrough = 0.0
    if c_det is not None and static_correction:
        # the omitted modes' static detuning per N of tuner force (the same residual flexibility)
        det_feedthrough = float(np.asarray(detuning) @ x_static) - float(np.sum(c_det * b / k_modal))
    load_fields = {}
    if loads is not None and b_loads is not None:
        load_fields = {"b_lorentz": b_loads[0], "b_pressure": b_loads[1]}
        names = (("feedthrough_lorentz_m_per_mv_m2", "detuning_feedthrough_lorentz_hz_per_mv_m2"),
                 ("feedthrough_pressure_m_per_mbar", "detuning_feedthrough_pressure_hz_per_mbar"))
        for f, bl, (y_name, det_name) in zip(loads, b_loads, names):
            x = static_response(system, bc, f) if static_correction else None
            load_fields[y_name] = 0.0 if x is None else float(s_row @ x) - float(np.sum(c * bl / k_modal))
            load_fields[det_name] = 0.0 if x is None or c_det is None else \
                float(np.asarray(detuning) @ x) - float(np.sum(c_det * bl / k_modal))
    e_z = system.axial_unit_displacement()
    mass_total = float(e_z @ system.M @ e_z)
    z = system.basis.mesh.p[1]
    src = {
        "kind": "fem", "harmonic": 0, "bc": bc, "code_version": __version__,
        "selection": {"keep": keep, "modes": modes, "fmax_hz": fmax_hz,
                      "coupling_rtol": COUPLING_RTOL, "rule": "fem.classify: U_z share >= U_r share, "
                      "U_theta share < 0.5"},
        "actuation": ("+1 N uniform axial traction on the left end face"
                      if bc == "fixed-free" else
                      "squeeze: +1 N on the left end face, -1 N on the right end face (uniform tractions)"),
        "sensor": "area-weighted mean axial displacement of the left end face",
        "static_compliance_m_per_n": full_static,
        "kept_static_compliance_m_per_n": kept_static,
        "cavity_mass_kg": mass_total, "length_m": float(z.max() - z.min()),
        "ndof": int(system.ndof), "excluded_modes": excluded,
    }
    if bc == "mid-fixed":
        src["pairs"] = [{"frequencies_hz": [float(f_long[i]), float(f_long[j])],
                         "halves": [halves[i], halves[j]],
                         "b_relative": [float(abs(b_all[i]) / bmax), float(abs(b_all[j]) / bmax)],
                         "c_relative": [float(abs(c_all[i]) / cmax), float(abs(c_all[j]) / cmax)],
                         "split_relative": float(abs(f_long[j] - f_long[i]) / f_long[i])}
                        for i, j in pairs if min(f_long[i], f_long[j]) <= f_top]
    src.update(source or {})
    logger.info(f"ROM {bc}: {chosen.size} modes, {f_long[chosen].min():.2f}-{f_top:.2f} Hz, "
             f"static feedthrough {feedthrough:.3e} m/N")
    return ModalROM(bc=bc, normalisation=normalisation, frequencies_hz=f_long[chosen],
                    modal_mass_kg=mass, damping_ratio=np.array(zeta, dtype=float), b=b, c=c,
                    feedthrough_m_per_n=feedthrough, source=src, mode_info=mode_info,
                    c_detuning_hz_per_unit=c_det, detuning_feedthrough_hz_per_n=det_feedthrough,
                    **load_fields)
