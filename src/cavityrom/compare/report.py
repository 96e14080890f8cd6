"""Markdown report of the Table 2 comparison: ``table2.md`` and ``summary.md``.

The text is generated from the numbers (nothing is hard-coded about which support agrees), and
the model's assumptions are printed next to them: a bare cavity, the material constants, the
beam-pipe lengths, no helium vessel, no tuner.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import TYPE_CHECKING, Any

from ..config import Config
from ..paper import PAPER_CITATION, PAPER_COLUMN
from .comparison import Table2Comparison
from .listing import distinct_elastic

if TYPE_CHECKING:
    from ..stage import ConfigPart

__all__ = ["model_assumptions", "assumptions_markdown", "table2_markdown", "summary_markdown"]

#: spread of ln(f_paper / f_model) within one family beyond which no single scaling explains it
_SCATTER = 0.25

_FAMILY_SHORT = {"rigid": "rigid", "longitudinal": "long.", "torsional": "tors.",
                 "bending": "bend.", "shell": "shell"}


def model_assumptions(config: Config | ConfigPart, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """What the computed model is, as a flat dict for the report (``extra``: e.g. mass, length)."""
    g, m = config.geometry, config.material
    out: dict[str, Any] = {
        "body": (
            f"bare {g.cells}-cell cavity (TESLA shape), axisymmetric: no helium vessel, no tuner, "
            "no couplers or ports, no flanges"
            + ("" if g.stiffening_rings.enabled else ", no stiffening rings")
        ),
        "wall_thickness_mm": g.wall_thickness_mm,
        "beam_pipe_radius_mm": g.beam_pipe_radius_mm,
        "beam_pipe_length_mm": list(g.beam_pipe_length_mm),
        "youngs_modulus_gpa": m.youngs_modulus_gpa,
        "poisson_ratio": m.poisson_ratio,
        "density_kg_m3": m.density_kg_m3,
        "mesh_size_mm": config.mesh.size_mm,
        "supports": (
            "clamped = all three displacement components zero on the named section: fixed-free "
            "clamps the right end face, mid-fixed the wall section in the mid-plane, fixed-fixed "
            "both end faces"
        ),
    }
    if g.stiffening_rings.enabled:
        out["stiffening_rings"] = (f"outer radius {g.stiffening_rings.outer_radius_mm} mm, "
                                   f"thickness {g.stiffening_rings.thickness_mm} mm")
    out.update(extra or {})
    return out


def assumptions_markdown(assumptions: dict[str, Any]) -> str:
    """The assumptions as a Markdown bullet list."""
    if not assumptions:
        return "_(model assumptions not recorded)_\n"
    labels = {
        "body": "Body", "wall_thickness_mm": "Wall thickness (mm)",
        "beam_pipe_radius_mm": "Beam-pipe radius (mm)",
        "beam_pipe_length_mm": "Beam-pipe lengths, left/right (mm)",
        "youngs_modulus_gpa": "Young's modulus (GPa)", "poisson_ratio": "Poisson ratio",
        "density_kg_m3": "Density (kg/m³)", "mesh_size_mm": "Mesh size (mm)",
        "supports": "Supports", "total_length_mm": "Total length (mm)", "mass_kg": "Mass (kg)",
        "harmonics": "Fourier harmonics", "stiffening_rings": "Stiffening rings",
        "shell_modes": "Shell modes", "sensitivity_mesh_size_mm": "Mesh size of the sensitivity re-solves (mm)",
    }
    lines = [f"- **{labels.get(k, k)}**: {v}" for k, v in assumptions.items()]
    return "\n".join(lines) + "\n"


def _fmt_hz(f: float) -> str:
    if math.isnan(f):
        return "—"
    return "0" if f == 0 else f"{f:.2f}"


def _pct(x: float) -> str:
    return "—" if math.isnan(x) else f"{100 * x:+.1f} %"


def _sens_lookup(cmp: Table2Comparison) -> dict[tuple[str, str, str], float]:
    return {(r.support, r.family, r.parameter): r.sensitivity for r in cmp.sensitivity}


def _support_paragraph(cmp: Table2Comparison, bc: str) -> str:
    rows = cmp.rows_of(bc)
    elastic = [r for r in rows if r.paper_hz > 0 and not math.isnan(r.computed_hz)]
    zeros = [r for r in rows if r.paper_hz == 0]
    listing = cmp.listings[bc]
    n_rigid = sum(e.is_rigid for e in listing)
    parts = []
    if elastic:
        rel = [r.relative_difference for r in elastic]
        within = sum(abs(x) <= 0.05 for x in rel)
        worst = max(elastic, key=lambda r: abs(r.relative_difference))
        fam = Counter(r.family for r in elastic)
        parts.append(
            f"Non-zero entries within 5 % of their computed partner: {within} of {len(elastic)}; "
            f"the mean |difference| is {100 * sum(map(abs, rel)) / len(rel):.1f} %, the "
            f"largest {_pct(worst.relative_difference)} (paper mode {worst.paper_mode}, "
            f"{worst.paper_hz:g} Hz against {worst.computed_hz:.2f} Hz, {worst.family})."
        )
        parts.append(
            "The assignment puts the paper's entries on these families: "
            + ", ".join(f"{k} × {v}" for k, v in fam.most_common()) + "."
        )
        # both 3-D planes of one computed n >= 1 mode assigned to two paper entries
        by_mode: dict[tuple[int, int], list] = {}
        for r in elastic:
            if r.harmonic >= 1:
                by_mode.setdefault((r.harmonic, r.index), []).append(r)
        pairs = [v for v in by_mode.values() if len(v) == 2]
        if pairs:
            parts.append(
                "Paper modes "
                + "; ".join(
                    f"{a.paper_mode}/{b.paper_mode} ({a.paper_hz:g}/{b.paper_hz:g} Hz, split "
                    f"{100 * abs(b.paper_hz / a.paper_hz - 1):.1f} %) take both planes of the computed "
                    f"n = {a.harmonic} {a.family} mode at {a.computed_hz:.2f} Hz"
                    for a, b in pairs)
                + ". The axisymmetric model gives both planes one frequency; a split in the paper's "
                "3-D model points to features that break the rotational symmetry (ports, "
                "couplers, supports) or to its mesh."
            )
        # per family: mean log difference and the parameter change that would close it
        sens = _sens_lookup(cmp)
        for family in sorted(fam):
            d = [math.log(r.paper_hz / r.computed_hz) for r in elastic if r.family == family]
            if len(d) > 1 and max(d) - min(d) > _SCATTER:
                parts.append(
                    f"For the {family} entries the paper's values scatter from "
                    f"{100 * (math.exp(min(d)) - 1):+.0f} % to {100 * (math.exp(max(d)) - 1):+.0f} % "
                    "of the model's: a wider spread than a change of E, ρ or the wall thickness "
                    "can explain, since each shifts a family's frequencies nearly uniformly."
                )
                continue
            mean_d = sum(d) / len(d)
            s_parts = []
            for p, label in (("youngs_modulus", "E"), ("wall_thickness", "wall thickness"),
                             ("beam_pipe_length", "beam-pipe length"), ("density", "density")):
                s = sens.get((bc, family, p), math.nan)
                if math.isnan(s) or abs(s) < 1e-3:
                    continue
                factor = math.exp(mean_d / s)
                s_parts.append(f"{label} {100 * (factor - 1):+.0f} %" if 0.5 <= factor <= 2
                               else f"{label} beyond a factor 2")
            off = 100 * (math.exp(mean_d) - 1)
            text = (f"For the {family} entr{'ies' if len(d) > 1 else 'y'} the paper's "
                    f"{'values are on average ' if len(d) > 1 else 'value is '}{abs(off):.1f} % "
                    f"{'above' if off > 0 else 'below'} the model's")
            if s_parts:
                text += ("; by the sensitivity of the family's first mode, the change of one "
                         "parameter alone that would close this is " + ", ".join(s_parts))
            parts.append(text + ".")
    single = distinct_elastic(listing)
    near = [(a, b) for a, b in zip(single, single[1:])
            if a.harmonic == b.harmonic and a.family == b.family
            and b.frequency_hz / a.frequency_hz - 1 < 0.01]
    if near:
        parts.append(
            "The model lists near-equal pairs of distinct modes of one family and harmonic ("
            + ", ".join(f"{a.frequency_hz:.2f}/{b.frequency_hz:.2f} Hz" for a, b in near[:4])
            + (", …" if len(near) > 4 else "") + ")"
            + (": with the mid-plane clamped the two halves vibrate as two nearly identical "
               "cantilevers (left and right), so each frequency comes twice, and four times in a "
               "3-D listing for n ≥ 1." if bc == "mid-fixed" else ".")
        )
    if zeros:
        parts.append(
            f"The paper lists {len(zeros)} zero(s); the model's 3-D listing has {n_rigid} rigid-body "
            f"mode(s) for this support"
            + (" (a free 3-D body has 6: three translations, three rotations; the axisymmetric model "
               "finds 2 at n = 0 and 2 pairs at n = 1)" if n_rigid == 6 else "")
            + ", so the paper's column does not list all rigid modes, or its solver suppressed some."
        )
    return " ".join(parts)


def table2_markdown(cmp: Table2Comparison) -> str:
    """``table2.md``: assumptions, a table per support, a factual paragraph per support."""
    out = ["# Table 2 of the paper against the computed modes", ""]
    out.append(f"Reference: {PAPER_CITATION}. Columns follow the paper's table (the prose "
               "contradicts itself on column numbers). The paper's ANSYS model is the TRIUMF "
               "nine-cell cavity imported from CAD, with material constants not stated; the "
               "computed model is the bare TESLA-shape cavity below, so differences are expected "
               "and are reported, not fitted away.")
    out += ["", "## Model assumptions", "", assumptions_markdown(cmp.assumptions)]
    out.append(
        f"Each paper entry is assigned one computed mode, one-to-one per support, by minimising the "
        f"total |ln f_paper − ln f_computed| (Hungarian algorithm) over the computed 3-D listing up "
        f"to {cmp.fmax_hz:.1f} Hz (each n ≥ 1 mode listed twice, rigid modes as zeros; paper zeros "
        f"go to rigid modes). Δ = (computed − paper) / paper; a \"near tie\" names another "
        f"computed mode, of another family or more than 2 % away from the assigned one, that is "
        f"nearly as close to the entry (within 2 % in frequency ratio): an assignment that a "
        f"small change of the model could flip."
    )
    for bc in cmp.supports:
        out += ["", f"## {bc} (paper column “{PAPER_COLUMN.get(bc, bc)}”)", ""]
        out.append("| mode | paper (Hz) | computed (Hz) | family | n | Δ |")
        out.append("|---:|---:|---:|---|---:|---:|")
        for r in cmp.rows_of(bc):
            n = "" if r.harmonic < 0 else str(r.harmonic)
            tie = "" if math.isnan(r.near_tie_hz) else f" (near tie: {r.near_tie_hz:.2f} Hz)"
            out.append(f"| {r.paper_mode} | {_fmt_hz(r.paper_hz)} | {_fmt_hz(r.computed_hz)} | "
                       f"{r.family or 'unmatched'} | {n} | {_pct(r.relative_difference)}{tie} |")
        listing = cmp.listings[bc]
        out += ["", f"Computed 3-D listing up to {cmp.fmax_hz:.1f} Hz ({len(listing)} entries): "
                + ", ".join(f"{_fmt_hz(e.frequency_hz)} ({_FAMILY_SHORT.get(e.family, e.family)}"
                            f"{'' if e.is_rigid else f', n={e.harmonic}'})"
                            for e in listing if e.copy == 0)
                + " — each n ≥ 1 entry counts twice.", ""]
        out.append(_support_paragraph(cmp, bc))
    out += ["", "## Measured microphonic lines", ""]
    out.append(lines_markdown(cmp))
    if cmp.sensitivity:
        out += ["", "## Sensitivity d(ln f)/d(ln p)", "", sensitivity_markdown(cmp)]
    return "\n".join(out) + "\n"


def lines_markdown(cmp: Table2Comparison) -> str:
    """Nearest computed mode per line and support, the scores and the verdict."""
    scores = cmp.scores("computed")
    n_lines = len(scores[0].matches) if scores else 0
    head = "| line (Hz) | " + " | ".join(s.support for s in scores) + " |"
    out = [head, "|---:|" + "---|" * len(scores)]
    for i, line in enumerate(x.line_hz for x in (scores[0].matches if scores else [])):
        cells = []
        for s in scores:
            m = s.matches[i]
            cells.append(f"{m.nearest_hz:.1f} ({_FAMILY_SHORT.get(m.family, m.family)}, {_pct(m.relative_distance)})")
        out.append(f"| {line:g} | " + " | ".join(cells) + " |")
    out += ["", "| support | mean ln-distance | chance value | score | p | lines within 5 % | "
            "modes in band |", "|---|---:|---:|---:|---:|---:|---:|"]
    for s in cmp.verdict.scores:
        out.append(f"| {s.support} ({s.source}) | {s.mean_log_distance:.3f} | "
                   f"{s.chance_log_distance:.3f} | {s.score:.2f} | {s.p_value:.3f} | {s.close_lines} | "
                   f"{s.modes_in_band} |")
    out += ["", "Score = mean |ln(f_line / f_nearest mode)| over the lines, divided by the same mean "
            "for frequencies spread log-uniformly over the band of the lines (±10 %): 1 is chance, "
            "smaller is better. Dividing by the chance value keeps a support from winning only "
            f"because its spectrum is denser. p = fraction of 4000 sets of {n_lines} random log-uniform "
            "lines in the band that sit at least as close to that spectrum (small p = a match "
            "chance does not explain); the verdict corrects the best support's p for picking the "
            "best of all supports scored (the same random sets, scored on every support). Rows "
            "marked (paper) score the non-zero entries of the paper's own Table 2 column the same "
            "way; the table stops after six modes, so the band above a column's last entry holds "
            "no modes there, which the chance value of that column includes.", "",
            f"**Verdict.** {cmp.verdict.text}"]
    return "\n".join(out)


def sensitivity_markdown(cmp: Table2Comparison) -> str:
    params = list(dict.fromkeys(r.parameter for r in cmp.sensitivity))
    keyed = {(r.support, r.family, r.parameter): r for r in cmp.sensitivity}
    modes = list(dict.fromkeys((r.support, r.family) for r in cmp.sensitivity))
    out = ["| support | family | n | f (Hz) | " + " | ".join(params) + " |",
           "|---|---|---:|---:|" + "---:|" * len(params)]
    for bc, fam in modes:
        first = next(keyed[bc, fam, p] for p in params if (bc, fam, p) in keyed)
        vals = [keyed[bc, fam, p].sensitivity if (bc, fam, p) in keyed else math.nan for p in params]
        out.append(f"| {bc} | {fam} | {first.harmonic} | {first.frequency_hz:.2f} | "
                   + " | ".join("—" if math.isnan(v) else f"{v:+.3f}" for v in vals) + " |")
    values = {r.parameter: (r.value, r.unit) for r in cmp.sensitivity}
    out += ["", "Wall thickness and pipe length: central differences in ln p on the full FE model "
            "(re-meshed); the pipe length scales both beam pipes. E and ρ: the eigenvalue "
            "derivative φᵀ(dK − λ dM)φ/(2λ) on the computed modes. Base values: "
            + ", ".join(f"{p} = {v:g} {u}" for p, (v, u) in values.items())
            + ". For a homogeneous body without end masses or end spring, E and ρ enter only "
              "as sqrt(E/ρ): +0.5 and −0.5 exactly."]
    return "\n".join(out)


def summary_markdown(cmp: Table2Comparison, timings: dict[str, float] | None = None,
                     files: list[str] | None = None, heading: bool = True) -> str:
    """``summary.md``: the headline numbers of the comparison (``heading=False``: no title)."""
    out = ["# cavityrom table2 — summary", ""] if heading else []
    for bc in cmp.supports:
        el = [r for r in cmp.rows_of(bc) if r.paper_hz > 0 and not math.isnan(r.computed_hz)]
        if el:
            mean = sum(abs(r.relative_difference) for r in el) / len(el)
            within = sum(abs(r.relative_difference) <= 0.05 for r in el)
            out.append(f"- **{bc}**: mean |Δ| {100 * mean:.1f} % over {len(el)} non-zero entries, "
                       f"{within} within 5 %; families "
                       + ", ".join(f"{k} × {v}" for k, v in Counter(r.family for r in el).most_common()))
    sub = "##" if heading else "###"
    out += ["", f"**Measured lines.** {cmp.verdict.text}", "", f"{sub} Model assumptions", "",
            assumptions_markdown(cmp.assumptions)]
    if timings:
        out += [f"{sub} Timings", ""] + [f"- {k}: {v:.1f} s" for k, v in timings.items()] + [""]
    if files:
        out += [f"{sub} Files", ""] + [f"- `{f}`" for f in files] + [""]
    return "\n".join(out)
