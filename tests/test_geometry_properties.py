"""Property-based geometry tests (hypothesis): sampled cavities either mesh correctly or are refused.

Samples cell shapes, wall thicknesses, cell counts and beam-pipe lengths around the TESLA values,
valid and invalid (zero, negative, non-finite, joints that do not meet). Each sample must either

- be refused with :class:`InputError` naming a config key (nothing else may escape), or
- mesh, and the mesh's mass equal the exact mass of the wall.

Oracle for the mass: the wall is the inner contour offset by t, so its volume is exactly
2 pi ∫∫ r dA = 2 pi ∫ [r t + n_r t^2/2 - kappa r t^2/2 - kappa n_r t^3/3] ds (offset
coordinates, area element (1 - kappa s) ds ds'); the thin-wall (Pappus) contour mass of
:meth:`CavityGeometry.contour_mass_kg` differs from it by exactly -2 pi rho (t^3/12) ∫ kappa n_r ds,
which is added here by quadrature on the exact segments. The mesh mass integrates the curved
second-order triangles; both must agree to 2e-5 (the baseline mesh agrees to 5e-8).

Example count: 20 with CAVITYROM_REDUCED=1 (CI), 150 otherwise (hypothesis settings profiles).
"""

from __future__ import annotations

import math
import os
import time

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cavityrom.config import config_from_dict, key_specs
from cavityrom.errors import InputError
from cavityrom.geometry import build_geometry, mesh_geometry
from cavityrom.geometry.contour import gauss_legendre

settings.register_profile("cavityrom-reduced", max_examples=20, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("cavityrom-full", max_examples=150, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = "cavityrom-reduced" if os.environ.get("CAVITYROM_REDUCED") == "1" else "cavityrom-full"

KEYS = {s.key for s in key_specs()}
DENSITY = 8570.0
MID = {"A": 42.0, "B": 42.0, "a": 12.0, "b": 19.0, "L": 57.7}
END_LEFT = {"A": 40.34, "B": 40.34, "a": 10.0, "b": 13.5, "L": 55.716}
END_RIGHT = {"A": 42.0, "B": 42.0, "a": 9.0, "b": 12.8, "L": 56.815}
BAD = st.sampled_from([0.0, -1.0, 1e-300, math.inf, -math.inf, math.nan, 1e6, 1e300, "3", True,
                       [1.0]])


@st.composite
def cavities(draw):
    """A nested config dict around the TESLA cavity; in one sample of four, one hostile value."""
    factor = st.floats(0.85, 1.15)
    pipe = st.one_of(st.just(0.0), st.floats(10.0, 150.0), st.floats(10.0, 150.0))
    f_req, f_iris, f_pipe = draw(factor), draw(factor), draw(st.floats(0.95, 1.05))
    req = 103.353 * f_req
    pipe_r = 39.0 * f_pipe
    geometry = {
        "cells": draw(st.integers(0, 3)),
        "wall_thickness_mm": 2.8 * draw(st.floats(0.2, 2.6)),
        "beam_pipe_radius_mm": pipe_r,
        "beam_pipe_length_mm": [draw(pipe), draw(pipe)],
    }
    for name, base, ri in (("mid_cell", MID, 35.0 * f_iris), ("end_cell_left", END_LEFT, pipe_r),
                           ("end_cell_right", END_RIGHT, pipe_r)):
        geometry[name] = dict({k: v * draw(factor) for k, v in base.items()}, Ri=ri, Req=req)
    kind = draw(st.integers(0, 7))
    if kind == 0:  # one hostile value anywhere
        section = draw(st.sampled_from(sorted(geometry)))
        value = draw(BAD)
        if isinstance(geometry[section], dict):
            geometry[section][draw(st.sampled_from(sorted(geometry[section])))] = value
        elif section == "beam_pipe_length_mm":
            geometry[section][draw(st.integers(0, 1))] = value
        else:
            geometry[section] = value
    elif kind == 1:  # a joint that does not meet, or a count out of range
        if draw(st.booleans()):
            geometry["end_cell_right"]["Req"] = req * 1.01
        else:
            geometry["cells"] = draw(st.sampled_from([-1, 1001, 2.5]))
    return {"geometry": geometry}


def exact_wall_mass_kg(geom) -> float:
    """Contour (Pappus) mass plus the exact thin-wall correction -2 pi rho t^3/12 ∫ kappa n_r ds."""
    t = geom.wall_thickness_mm
    u, w = gauss_legendre(64)
    integral = 0.0
    for seg in geom.segments_mm:
        integral += float((seg.curvature(u) * seg.normal(u)[:, 0] * seg.speed(u) * w).sum())
    return geom.contour_mass_kg(DENSITY) - 2 * math.pi * DENSITY * t**3 / 12 * integral * 1e-9


@settings.get_profile(PROFILE)
@given(data=cavities())
def test_sampled_cavity_meshes_with_exact_mass_or_is_refused(data):
    t0 = time.perf_counter()
    try:
        cfg = config_from_dict(data)
        geom = build_geometry(cfg.geometry)
    except InputError as exc:
        assert exc.parameter in KEYS, exc          # refused, naming a key the user can set
        assert "np.float64" not in str(exc)
        event(f"refused: {exc.parameter}")
        return
    event("meshed")
    t = cfg.geometry.wall_thickness_mm
    mesh = mesh_geometry(geom, max(t / 2, 1.0))
    mass = mesh.mass_kg(DENSITY)
    exact = exact_wall_mass_kg(geom)
    assert mass == pytest.approx(exact, rel=2e-5)
    assert sorted(mesh.boundaries) == ["end_left", "end_right", "inner", "mid", "outer"]
    assert time.perf_counter() - t0 < 60                   # nothing hangs


def test_exact_mass_oracle_on_the_default_cavity():
    """The oracle itself: on the TESLA cavity the correction is tiny and the mesh agrees to 1e-6."""
    cfg = config_from_dict({})
    geom = build_geometry(cfg.geometry)
    exact = exact_wall_mass_kg(geom)
    assert abs(exact / geom.contour_mass_kg(DENSITY) - 1) < 1e-5
    assert mesh_geometry(geom, 2.8).mass_kg(DENSITY) == pytest.approx(exact, rel=1e-6)
