"""Presenting a calibration: ``calibration.json``, ``calibrated.toml``, the figure, the summary.

All made from a :class:`~cavityrom.calibrate.driver.CalibrationResult`; nothing is computed here.
``calibration.json`` (schema ``cavityrom.calibration/1``) is strict JSON: ``null`` marks a
quantity that is not defined (the standard error of an unidentified parameter, the correlation
of a pair involving one, the error when there are no more targets than identifiable directions).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .._io import save_figure, write_json, write_text
from .._layout import fixed_margins, styled, subplots
from .driver import CalibrationResult
from .residuals import mean_errors_by_support

__all__ = ["CALIBRATION_SCHEMA", "calibration_dict", "toml_text", "summary_markdown",
           "targets_figure", "save_outputs", "format_value", "verdict",
           "CONSISTENT_RMS"]

CALIBRATION_SCHEMA = "cavityrom.calibration/1"
#: an RMS relative error after the fit above this means no parameter values within the bounds
#: reproduce the targets with this model (mesh error ~1e-4, measured frequencies ~1 %, the
#: scatter of wall thickness and E at 2 K a few % are what a consistent model leaves)
CONSISTENT_RMS = 0.05


def verdict(result: CalibrationResult) -> str:
    """One sentence: does the fitted model reproduce the targets (:data:`CONSISTENT_RMS`)?"""
    ratio = np.array(result.model_after_hz) / np.array([t.frequency_hz for t in result.targets])
    rms = float(np.sqrt(np.mean(np.log(ratio) ** 2)))
    names = ", ".join(p.label for p in result.parameters)
    if rms <= CONSISTENT_RMS:
        return (f"The fitted model reproduces the targets to an RMS of {100 * rms:.2g} % "
                f"(at most {100 * CONSISTENT_RMS:g} %: consistent with this model).")
    return (f"No values of {names} within their bounds reproduce the targets with this model: "
            f"the best fit leaves an RMS error of {100 * rms:.3g} % (more than "
            f"{100 * CONSISTENT_RMS:g} %, what mesh, measurement and material scatter explain); "
            "the standard errors then measure this misfit, not the scatter of the targets.")


def format_value(value: float, error: float | None) -> str:
    """``3.1002 ± 0.0031`` (two significant digits of the error), or 3 digits without one."""
    if error is None or not math.isfinite(error):
        return f"{value:.3g}"
    if error <= 0:
        return f"{value:.6g} ± 0"
    digits = max(0, 1 - int(math.floor(math.log10(error))))
    return f"{value:.{digits}f} ± {error:.2g}"


def calibration_dict(result: CalibrationResult) -> dict[str, Any]:
    """Values, errors, correlation, singular values, residuals and assignment, as JSON types."""
    ident = result.identifiability
    params = []
    for i, p in enumerate(result.parameters):
        params.append({"key": p.key, "item": p.item, "label": p.label, "unit": p.unit,
                       "lower": p.lo, "upper": p.hi, "start": result.start[i],
                       "value": result.values[i], "identifiable": ident.identifiable[i],
                       "standard_error": ident.standard_errors[i], "ci95_half_width": ident.ci95[i],
                       "at_bound": result.at_bound[i] if result.at_bound else None})
    targets = []
    for i, t in enumerate(result.targets):
        a, b = result.assignment_before[i], result.assignment_after[i]
        targets.append({
            "support": t.support, "frequency_hz": t.frequency_hz, "family": t.family,
            "harmonic": t.harmonic, "weight": t.weight, "tied": t.tied,
            "model_before_hz": result.model_before_hz[i], "model_after_hz": result.model_after_hz[i],
            "residual_before": result.residuals_before[i], "residual_after": result.residuals_after[i],
            "mode_before": {"family": a.family, "harmonic": a.harmonic, "index": a.index, "copy": a.copy},
            "mode_after": {"family": b.family, "harmonic": b.harmonic, "index": b.index, "copy": b.copy}})
    rb, ra = np.array(result.residuals_before), np.array(result.residuals_after)
    return {
        "schema": CALIBRATION_SCHEMA,
        "verdict": verdict(result),
        "mean_relative_error_by_support_before": mean_errors_by_support(result.targets,
                                                                        result.model_before_hz),
        "mean_relative_error_by_support_after": mean_errors_by_support(result.targets,
                                                                       result.model_after_hz),
        "residual_definition": "sqrt(weight) * ln(f_model / f_target)",
        "parameters": params,
        "correlation": ident.correlation,
        "singular_values": ident.singular_values,
        "rank": ident.rank, "degrees_of_freedom": ident.dof, "residual_sigma": ident.sigma,
        "unidentifiable_directions": [{"vector_scaled": v, "sentence": s} for v, s in
                                      zip(ident.null_directions, ident.sentences)],
        "identified_combinations": ident.combinations,
        "targets": targets,
        "rms_log_residual_before": float(np.sqrt(np.mean(rb ** 2))),
        "rms_log_residual_after": float(np.sqrt(np.mean(ra ** 2))),
        "iterations": result.iterations, "jacobian_evaluations": result.njev,
        "function_evaluations": result.nfev, "work": result.work,
        "status": result.status, "message": result.message, "elapsed_s": result.elapsed_s,
    }


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {v!r}")


def toml_text(data: dict[str, Any], header: str = "") -> str:
    """A nested dict of config values (``Config.to_dict()``) as TOML text."""
    lines = [f"# {h}" for h in header.splitlines()] if header else []

    def table(name: str, d: dict) -> None:
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        if name:
            lines.append(f"\n[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{name}.{k}" if name else k, v)

    table("", data)
    return "\n".join(lines).lstrip("\n") + "\n"


def _reduced_sentence(work: dict) -> str:
    """What ``--method reduced`` did, from its work counters (empty for the full method)."""
    if "corrections" not in work:
        return ""
    return (f" Reduced-basis model (offline phase {work.get('offline_s', 0.0):.1f} s, not in the "
            f"time above): {work.get('reduced', 0)} reduced evaluations (largest "
            f"frequency error estimate {work.get('error_estimate_max', 0.0):.2g}), corrected onto "
            f"the full model {work['corrections']} times (one fresh-mesh solve each; the fresh "
            f"and the moved mesh differed by up to {work.get('correction_max', 0.0):.2g} in "
            "frequency).")


def summary_markdown(result: CalibrationResult, heading: bool = True) -> str:
    """The calibration report: values ± errors, identifiability, residuals, iterations."""
    ident = result.identifiability
    rb, ra = np.array(result.residuals_before), np.array(result.residuals_after)
    out = (["# cavityrom calibrate", ""] if heading else []) + [
        f"{len(result.targets)} targets, {len(result.parameters)} parameters; "
        f"{result.njev} iterations (Jacobian evaluations), {result.nfev} residual evaluations, "
        f"{result.work.get('evaluations', 0)} model evaluations with "
        f"{result.work.get('solves', 0)} FE solves and {result.work.get('meshes', 0)} meshes (the "
        + ("other evaluations were reduced solves" if "corrections" in result.work else
           "other evaluations reused a cached solve: E, and ρ without end masses, scale the "
           "frequencies exactly") + f"), {result.elapsed_s:.1f} s. "
        f"Optimiser: {result.message}" + _reduced_sentence(result.work), "",
        f"RMS of the weighted log residuals: {np.sqrt(np.mean(rb ** 2)):.4g} before, "
        f"{np.sqrt(np.mean(ra ** 2)):.4g} after (≈ the RMS relative frequency error). "
        + verdict(result), "",
        "| support | targets | mean abs. relative error before | after |", "|---|---|---|---|"]
    eb = mean_errors_by_support(result.targets, result.model_before_hz)
    ea = mean_errors_by_support(result.targets, result.model_after_hz)
    out += [f"| {bc} | {sum(t.support == bc for t in result.targets)} | {100 * eb[bc]:.2f} % | "
            f"{100 * ea[bc]:.2f} % |" for bc in eb]
    out += ["", "| parameter | start | fitted (± standard error) | 95 % interval ± | bounds |",
            "|---|---|---|---|---|"]
    for i, p in enumerate(result.parameters):
        se = ident.standard_errors[i]
        if ident.identifiable[i]:
            val = format_value(result.values[i], se) if se is not None else f"{result.values[i]:.6g}"
        else:
            val = f"not identified (ended at {result.values[i]:.3g})"
        ci = "" if ident.ci95[i] is None else f"{ident.ci95[i]:.2g}"
        bound = " (at a bound)" if result.at_bound and result.at_bound[i] else ""
        out.append(f"| `{p.label}` ({p.unit}) | {result.start[i]:.6g} | {val}{bound} | {ci} | "
                   f"[{p.lo:.6g}, {p.hi:.6g}] |")
    out += ["", "Singular values of the scaled Jacobian (parameters scaled to their bounds): "
            + ", ".join(f"{s:.3g}" for s in ident.singular_values)
            + f"; rank {ident.rank}, {ident.dof} residual degrees of freedom"
            + (f", residual σ = {ident.sigma:.3g}." if ident.sigma is not None else
               "; no residual variance (as many targets as identifiable directions): no errors.")]
    if ident.sentences:
        out += ["", "**Unidentifiable directions.**", ""] + [f"- {s}" for s in ident.sentences]
    labels = [p.label for p in result.parameters]
    if len(labels) > 1:
        out += ["", "Correlation of the fitted parameters (blank: not identified):", "",
                "| | " + " | ".join(f"`{x}`" for x in labels) + " |",
                "|---" * (len(labels) + 1) + "|"]
        for i, row in enumerate(ident.correlation):
            out.append(f"| `{labels[i]}` | " + " | ".join("" if c is None else f"{c:+.3f}" for c in row)
                       + " |")
    out += ["", "Targets and the model before/after (residual = sqrt(w) ln(f_model/f_target)):", "",
            "| support | target (Hz) | tied to | mode after | before (Hz) | residual | after (Hz) | residual |",
            "|---|---|---|---|---|---|---|---|"]
    for i, t in enumerate(result.targets):
        a = result.assignment_after[i]
        tie = f"{t.family} n={t.harmonic}" if t.tied else "(assigned)"
        out.append(f"| {t.support} | {t.frequency_hz:.6g} | {tie} | {a.family} n={a.harmonic} "
                   f"#{a.index}{'b' if a.copy else ''} | {result.model_before_hz[i]:.6g} | "
                   f"{result.residuals_before[i]:+.4f} | {result.model_after_hz[i]:.6g} | "
                   f"{result.residuals_after[i]:+.4f} |")
    out += ["", "Iterations:", "", "| iteration | rms log residual | " +
            " | ".join(f"`{x}`" for x in labels) + " |", "|---" * (len(labels) + 2) + "|"]
    for it in result.iterations:
        out.append(f"| {it['iteration']} | {it['rms_log_residual']:.4g} | "
                   + " | ".join(f"{v:.6g}" for v in it["values"]) + " |")
    out += ["", "Files: calibration.json, calibrated.toml (runnable: `cavityrom run --config "
            "calibrated.toml`), targets.png, summary.md.", ""]
    return "\n".join(out)


@styled
def targets_figure(result: CalibrationResult, path: str | Path) -> Path:
    """Model frequency against target frequency, before and after, one marker per support."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    f_t = np.array([t.frequency_hz for t in result.targets])
    fig, (ax, ax2) = subplots(1, 2, figsize=(11, 4.6))
    markers = "osD^v<>"
    for k, bc in enumerate(dict.fromkeys(t.support for t in result.targets)):
        sel = np.array([t.support == bc for t in result.targets])
        mk = markers[k % len(markers)]
        ax.scatter(f_t[sel], np.array(result.model_before_hz)[sel], marker=mk, facecolors="none",
                   edgecolors="0.5", label=f"{bc}, before")
        ax.scatter(f_t[sel], np.array(result.model_after_hz)[sel], marker=mk, label=f"{bc}, after")
        idx = np.flatnonzero(sel) + 1
        ax2.plot(idx, 100 * np.array(result.residuals_before)[sel], mk, mfc="none", color="0.5")
        ax2.plot(idx, 100 * np.array(result.residuals_after)[sel], mk, label=bc)
    lo, hi = f_t.min() * 0.8, f_t.max() * 1.25
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8, label="model = target")
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):  # plain numbers at 1, 2, 5 x 10^k Hz
        axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("target frequency (Hz)")
    ax.set_ylabel("model frequency (Hz)")
    ax.set_title("Targets against the model (open: before, filled: after)")
    ax.legend(fontsize=7)
    ax2.axhline(0, color="k", lw=0.8)
    ax2.set_xlabel("target number")
    ax2.set_ylabel("weighted log residual × 100 (≈ %)")
    ax2.set_title("Residuals (open: before, filled: after)")
    ax2.legend(fontsize=7)
    fixed_margins(fig, left=0.8, right=0.2, bottom=0.6, top=0.4, cols=2, wgap=0.9)
    return save_figure(fig, path)


def save_outputs(result: CalibrationResult, folder: str | Path, source: str = "",
                 extra_markdown: str = "") -> list[Path]:
    """Write calibration.json, calibrated.toml, targets.png and summary.md into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    header = ("cavityrom calibrate: the input config with the fitted values"
              + (f"\n{source}" if source else "") + "\nfitted: "
              + ", ".join(f"{p.label} = {v:.9g}" for p, v in zip(result.parameters, result.values)))
    paths = [write_json(folder / "calibration.json", calibration_dict(result)),
             write_text(folder / "calibrated.toml", toml_text(result.fitted_config.to_dict(), header)),
             targets_figure(result, folder / "targets.png")]
    text = summary_markdown(result) + extra_markdown
    text += "\nTargets against the model, before and after\n\n![targets](targets.png)\n"
    paths.append(write_text(folder / "summary.md", text))
    return paths
