"""The detuning stage's core: Slater's vector, the wall loads, the static figures and the
per-mode detuning coefficients (issue 13).

Definitions (n = 0 dof vector x of the mechanical model, m; π-mode frequency f):

- Slater's vector g (Hz/m per dof), Δf = gᵀx (:mod:`cavityrom.detuning.wall`);
- tuner stretch: right end face clamped, a uniform axial traction of total F = 1 N on the left
  end face pulling in −z (with the clamp's reaction, equal and opposite end forces); the length
  change ΔL = −ū_left (ū: area-weighted mean U_z of the face) and the axial stiffness F/ΔL;
  the tuning sensitivity df/dL = gᵀx / ΔL (Hz/m);
- Lorentz detuning: the radiation pressure p = (μ0|H|² − ε0|E|²)/4 of the π mode at Eacc = 1 MV/m
  on the inner wall, pushing along the normal out of the vacuum where p > 0;
  K_L = gᵀx (Hz/(MV/m)², Δf = K_L Eacc²) for both end faces clamped, one end free (right end
  clamped; and the mirror case, left end clamped) and against the stiffness k_end of an axial
  spring between the left end face and ground (right end clamped);
- helium pressure: a uniform pressure of 1 mbar = 100 Pa on the outer wall surface (not the end
  faces), pushing the wall inwards (towards the axis), both end faces clamped:
  df/dp = gᵀx (Hz/mbar; positive p = the helium bath pressure rises, the vacuum stays inside);
- per ROM support (``by_support``, issue 21): K_L and df/dp of the supports a ROM can belong to
  (:data:`~cavityrom.supports.ACTUATED_SUPPORTS`), each on the system its modes were solved on
  (the end spring included): the oracle of the ROM's modal sums plus residuals. A free-free body
  has rigid modes R, so the load is first balanced by inertia relief, f̃ = f − MR(RᵀMR)⁻¹Rᵀf
  (φᵀf̃ = φᵀf for every elastic mode), one axial dof is held, and the rigid part of the solution
  is projected out (x M-orthogonal to R, as :func:`cavityrom.rom.boundary.static_response`
  defines the static response by a bordered system instead);
- per mode: each n = 0 mode φ (mass-normalised, as the fem stage stores it) detunes by gᵀφ Hz
  per unit modal coordinate (m·kg^½); per µm of mean axial motion of the left end face it is
  gᵀφ / (aᵀφ) · 1e-6 (null when the left end does not move). Modes with n >= 1 vary as cos nθ
  (or sin nθ) around the axis, so their Slater integral carries ∫₀^{2π} cos nθ dθ = 0: no
  first-order detuning of the (axisymmetric) π mode; :func:`higher_harmonic_check` shows it by
  quadrature over θ.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..fem.springs import check_spring
from ..fem.supports import balanced_load, rigid_body_fields
from ..fem.surface import boundary_load, face_mean_row, wall_quadrature
from ..supports import ACTUATED_SUPPORTS
from .statics import StaticSolver, clamp_dofs
from .wall import wall_fields_at

__all__ = ["WallOperators", "wall_operators", "DetuningResult", "analyse_detuning",
           "K_END_RANGE_N_PER_M", "HELIUM_PRESSURE_PA", "higher_harmonic_check", "mode_detuning",
           "support_statics"]

logger = logging.getLogger(__name__)

#: the range of the K_L(k_end) curve (N/m) and its number of points
K_END_RANGE_N_PER_M = (1e5, 1e10)
K_END_POINTS = 26
#: 1 mbar in Pa
HELIUM_PRESSURE_PA = 100.0
#: tuner force of the stretch case (N)
STRETCH_FORCE_N = 1.0


@dataclass
class WallOperators:
    """Slater's vector and the wall loads on the n = 0 dofs of one mechanical system.

    ``g`` (Hz/m), ``lorentz`` (N, at Eacc = 1 MV/m), ``helium`` (N, 1 mbar on the outer wall),
    ``stored_energy_j`` (U at 1 MV/m), ``frequency_hz`` (π mode), the wall profile ``wall``
    (r, z, s, p in Pa at 1 MV/m, normal into the metal) and ``nudge_m`` (largest move of a
    quadrature point into the vacuum mesh).
    """

    g: np.ndarray
    lorentz: np.ndarray
    helium: np.ndarray
    frequency_hz: float
    stored_energy_j: float
    wall: dict
    nudge_m: float


def wall_operators(system, rf, helium_pressure_pa: float = HELIUM_PRESSURE_PA) -> WallOperators:
    """g, the Lorentz load and the helium load on ``system`` (n = 0) from the rf artifact.

    Parameters
    ----------
    system : HarmonicSystem
        The fem stage's n = 0 system (``modes.system(0)``), boundaries ``inner`` and ``outer``.
    rf : RFResult
        π mode at Eacc = 1 MV/m (``rf.field``), its stored energy.

    Returns
    -------
    WallOperators
        ``g_i = −f ∫(μ0H² − ε0E²) φ_i·n dS / (4U)``, ``l_i = ∫ p φ_i·n dS``,
        ``h_i = −P ∫ φ_i·n_out dS`` (n_out the outward normal of the outer wall).
    """
    if system.harmonic != 0:
        raise InputError("system.harmonic", "Slater's vector lives on the n = 0 dofs")
    quad = wall_quadrature(system, "inner")
    mh, me, nudge = wall_fields_at(rf.field, quad)
    q = boundary_load(quad, mh - me, system.ndof)
    f, U = float(rf.field.frequency_hz), float(rf.stored_energy_j_at_1mv_m)
    outer = wall_quadrature(system, "outer")
    # boundary_load integrates along minus the quadrature normal; on the outer wall that is the
    # inward normal, the direction a pressure from outside pushes
    helium = boundary_load(outer, np.full(outer.r.size, helium_pressure_pa), system.ndof)
    order = np.lexsort((quad.r, quad.z))
    seg = np.hypot(np.diff(quad.r[order]), np.diff(quad.z[order]))
    s = np.empty(order.size)
    s[order] = np.concatenate([[0.0], np.cumsum(seg)])
    wall = {"r": quad.r, "z": quad.z, "s": s, "p": (mh - me) / 4, "nr": -quad.nr, "nz": -quad.nz,
            "quad": quad}
    return WallOperators(g=-f * q / (4 * U), lorentz=q / 4, helium=helium, frequency_hz=f,
                         stored_energy_j=U, wall=wall, nudge_m=nudge)


def higher_harmonic_check(wall_ops: WallOperators, modal, n_theta: int = 64) -> list[dict]:
    """Slater's integral of the first mode of each support at n = 1 (and 2), by quadrature in θ.

    For a mode U(r, z) cos nθ the 3-D integral is ∫ w U·n r ds · ∫₀^{2π} cos nθ dθ; the θ rule
    (``n_theta`` points) gives its value next to the same integral with |cos nθ| (the size it
    would have if the variation did not cancel), in Hz per unit modal coordinate.
    """
    out = []
    wall_ops.wall["quad"]
    theta = 2 * np.pi * np.arange(n_theta) / n_theta
    for (bc, n), X in sorted(modal.shapes.items()):
        if n == 0 or X.shape[1] == 0:
            continue
        rows = [m for m in modal.select(bc=bc, harmonic=n) if m.family != "rigid"]
        if not rows:
            continue
        m = rows[0]
        system = modal.system(n)
        phi = X[:, m.index - 1]
        # the meridional profile ∫ w U·n dS of the mode, with the n = 0 Slater weights; g lives
        # on the n = 0 dof layout, which is the same for every harmonic (one vector P2 basis)
        profile = float(wall_ops.g @ _rz_only(system, phi)) / (2 * np.pi)
        w = 2 * np.pi / n_theta
        out.append({"bc": bc, "harmonic": n, "index": m.index, "frequency_hz": m.frequency_hz,
                    "family": m.family,
                    "detuning_hz_per_unit": profile * float(np.sum(np.cos(n * theta)) * w),
                    "without_cancellation_hz_per_unit": abs(profile) * float(np.sum(np.abs(np.cos(n * theta))) * w)})
    return out


def _rz_only(system, phi: np.ndarray) -> np.ndarray:
    x = np.array(phi, dtype=float)
    x[system.component_dofs["theta"]] = 0.0
    return x


def mode_detuning(g: np.ndarray, system, modal, bcs: list[str] | None = None) -> list[dict]:
    """Per n = 0 mode of each support: gᵀφ (Hz per unit mass-normalised coordinate) and Hz per
    µm of left-end motion (``null`` when the left end face does not move)."""
    a = face_mean_row(system, "end_left")
    rows = []
    for bc in bcs or modal.supports:
        X = modal.shapes.get((bc, 0))
        if X is None:
            continue
        for m in modal.select(bc=bc, harmonic=0):
            if m.family == "rigid":
                continue
            phi = X[:, m.index - 1]
            d, y = float(g @ phi), float(a @ phi)
            per_um = None if abs(y) < 1e-9 * np.abs(phi).max() else d / y * 1e-6
            rows.append({"bc": bc, "index": m.index, "frequency_hz": m.frequency_hz,
                         "family": m.family, "detuning_hz_per_unit": d,
                         "left_end_m_per_unit": y, "detuning_hz_per_um": per_um})
    return rows


def _free_free_static(system, load: np.ndarray) -> np.ndarray:
    """The elastic static response of a free body: balanced load, one axial dof held, the rigid
    part projected out (x M-orthogonal to the rigid fields)."""
    R = rigid_body_fields(system)
    MR = np.asarray(system.M @ R)
    z = system.component_dofs["z"]
    held = np.array([z[np.argmin(system.basis.doflocs[1][z])]])
    x = StaticSolver(system, held).solve(balanced_load(system, load))
    return x - R @ np.linalg.solve(R.T @ MR, MR.T @ x)


def support_statics(modal, g: np.ndarray, lorentz: np.ndarray, helium: np.ndarray,
                    supports: tuple[str, ...] = ACTUATED_SUPPORTS) -> dict[str, dict]:
    """K_L (Hz/(MV/m)²) and df/dp (Hz/mbar) of each support from one static solve each.

    Parameters
    ----------
    modal : ModalResult
        Its :meth:`support_system` (the end spring where the support has one).
    g, lorentz, helium : (ndof,) arrays
        Slater's vector and the wall loads of :func:`wall_operators`.
    supports : tuple of str

    Returns
    -------
    dict
        ``{bc: {"lorentz_coefficient_hz_per_mv_m2", "pressure_sensitivity_hz_per_mbar",
        "end_spring_n_per_m"}}``.
    """
    out = {}
    for bc in supports:
        system = modal.support_system(0, bc)
        if bc == "free-free":
            xl, xp = _free_free_static(system, lorentz), _free_free_static(system, helium)
        else:
            solver = StaticSolver(system, system.clamped_dofs(bc))
            xl, xp = solver.solve(lorentz), solver.solve(helium)
        out[bc] = {"lorentz_coefficient_hz_per_mv_m2": float(g @ xl),
                   "pressure_sensitivity_hz_per_mbar": float(g @ xp),
                   "end_spring_n_per_m": modal.end_spring_n_per_m if system is not modal.system(0)
                   else None}
    return out


@dataclass
class DetuningResult:
    """Everything the detuning stage computed (``detuning.json`` is :meth:`to_dict`)."""

    pi_mode_frequency_hz: float
    loaded_q: float
    axial_stiffness_n_per_m: float
    tuning_sensitivity_hz_per_m: float
    lorentz_coefficient_hz_per_mv_m2: dict
    lorentz_vs_end_stiffness: list
    pressure_sensitivity_hz_per_mbar: float
    mode_detuning: list
    higher_harmonics: list
    slater_check: dict | None
    wall_profile: dict
    end_spring_n_per_m: float | None
    mesh: dict
    nudge_m: float
    timings_s: dict = field(default_factory=dict)
    g: np.ndarray | None = field(default=None, repr=False)
    #: K_L and df/dp per ROM support (:func:`support_statics`)
    by_support: dict = field(default_factory=dict)
    #: the wall loads on the n = 0 dofs: N per (MV/m)² (Lorentz) and N per mbar (helium)
    lorentz_load: np.ndarray | None = field(default=None, repr=False)
    helium_load: np.ndarray | None = field(default=None, repr=False)

    @property
    def half_bandwidth_hz(self) -> float:
        """f / (2 Q_L), the half-bandwidth of the loaded cavity."""
        return self.pi_mode_frequency_hz / (2 * self.loaded_q)


def analyse_detuning(modal, rf, k_end: float | None = None, slater_check: bool = False,
                     check_amplitudes: tuple[float, ...] | None = None,
                     check_central: bool = True) -> DetuningResult:
    """Static detuning figures and per-mode coefficients (module docstring).

    Parameters
    ----------
    modal : ModalResult
        The fem stage's artifact (its n = 0 system and n = 0 mode shapes).
    rf : RFResult
        The rf stage's artifact (π mode at Eacc = 1 MV/m).
    k_end : float, optional
        ``supports.end_spring_n_per_m`` when the elastic end support is on: K_L at that k_end is
        reported too (> 0).
    slater_check : bool
        Also re-solve the RF mode on the moved vacuum mesh (:mod:`cavityrom.detuning.resolve`).
    check_amplitudes : tuple of float, optional
        Peak wall displacements (m) of the re-solve check.
    check_central : bool
        Central (two re-solves per amplitude) or one-sided differences in that check.

    Returns
    -------
    DetuningResult
    """
    if rf is None:
        raise InputError("rf", "the detuning stage needs the rf stage's pi mode (run `cavityrom rf` "
                               "or the whole pipeline)")
    if k_end is not None:
        check_spring(k_end)
    t = {}
    t0 = time.perf_counter()
    system = modal.system(0)
    t["assembly (reused if cached)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ops = wall_operators(system, rf)
    g = ops.g
    t["wall integrals (Slater, loads)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    a_left = face_mean_row(system, "end_left")
    face_mean_row(system, "end_right")
    right = StaticSolver(system, clamp_dofs(system, ("end_right",)))
    left = StaticSolver(system, clamp_dofs(system, ("end_left",)))
    both = StaticSolver(system, clamp_dofs(system, ("end_left", "end_right")))
    spring = StaticSolver(system, clamp_dofs(system, ("end_left", "end_right"), ("end_left",)))
    t["factorisations (4 clamp sets)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    x_stretch = right.solve(-STRETCH_FORCE_N * a_left)
    dL = -float(a_left @ x_stretch)
    stiffness = STRETCH_FORCE_N / dL
    dfdl = float(g @ x_stretch) / dL
    x_both = both.solve(ops.lorentz)
    x_free_left = right.solve(ops.lorentz)
    x_free_right = left.solve(ops.lorentz)
    kl = {"both-clamped": float(g @ x_both), "one-free": float(g @ x_free_left),
          "one-free-right": float(g @ x_free_right)}
    x0 = spring.solve(ops.lorentz)
    y = spring.solve(a_left)
    ks = np.logspace(np.log10(K_END_RANGE_N_PER_M[0]), np.log10(K_END_RANGE_N_PER_M[1]), K_END_POINTS)
    if k_end is not None:
        ks = np.unique(np.append(ks, k_end))

    def kl_of(k: float) -> float:
        x = x0 - y * (k * float(a_left @ x0) / (1 + k * float(a_left @ y)))
        return float(g @ x)

    curve = [{"k_end_n_per_m": float(k), "lorentz_coefficient_hz_per_mv_m2": kl_of(k)} for k in ks]
    kl["flange-released"] = float(g @ x0)          # k_end -> 0: the spring face free axially only
    if k_end is not None:
        kl["end-spring"] = kl_of(k_end)
    x_he = both.solve(ops.helium)
    dfdp = float(g @ x_he)
    by_support = support_statics(modal, g, ops.lorentz, ops.helium)
    t["static solves"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    modes_rows = mode_detuning(g, system, modal)
    higher = higher_harmonic_check(ops, modal)
    t["per-mode detuning"] = time.perf_counter() - t0
    check = None
    if slater_check:
        from .resolve import slater_vs_resolve

        t0 = time.perf_counter()
        check = slater_vs_resolve(rf, system, ops, {"tuner stretch": x_stretch, "Lorentz load": x_both},
                                  cavity_mesh=modal.cavity.mesh, amplitudes=check_amplitudes,
                                  central=check_central)
        t["Slater vs re-solve"] = time.perf_counter() - t0
    wall = ops.wall
    order = np.argsort(wall["s"])
    profile = {"s_m": wall["s"][order], "r_m": wall["r"][order], "z_m": wall["z"][order],
               "pressure_pa_at_1mv_m": wall["p"][order],
               "normal_displacement_m_at_1mv_m": _normal_displacement(system, wall, x_both)[order],
               "normal_displacement_one_free_m_at_1mv_m": _normal_displacement(system, wall, x_free_left)[order]}
    logger.info("detuning: k = %.3f kN/mm, df/dL = %.1f kHz/mm, K_L = %.3f (both clamped) / %.3f "
                "(one free) Hz/(MV/m)^2, df/dp = %.2f Hz/mbar", stiffness * 1e-6, dfdl * 1e-6,
                kl["both-clamped"], kl["one-free"], dfdp)
    return DetuningResult(
        pi_mode_frequency_hz=ops.frequency_hz, loaded_q=float(rf.loaded_q),
        axial_stiffness_n_per_m=stiffness, tuning_sensitivity_hz_per_m=dfdl,
        lorentz_coefficient_hz_per_mv_m2=kl, lorentz_vs_end_stiffness=curve,
        pressure_sensitivity_hz_per_mbar=dfdp, mode_detuning=modes_rows, higher_harmonics=higher,
        slater_check=check, wall_profile=profile, end_spring_n_per_m=k_end,
        mesh={"mechanical_ndof": int(system.ndof), "rf_nodes": int(rf.field.mesh.n_nodes),
              "wall_points": int(wall["r"].size)},
        nudge_m=ops.nudge_m, timings_s=t, g=g, by_support=by_support, lorentz_load=ops.lorentz,
        helium_load=ops.helium)


def _normal_displacement(system, wall: dict, x: np.ndarray) -> np.ndarray:
    """u·n (n out of the vacuum) at the wall quadrature points."""
    quad = wall["quad"]
    parts = []
    for b, ds in quad.parts:
        u = b.interpolate(x)
        v = np.asarray(u)
        parts.append((v[0].ravel(), v[1].ravel()))
    ur, uz = (np.concatenate(c) for c in zip(*parts))
    return ur * wall["nr"] + uz * wall["nz"]
