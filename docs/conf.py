"""Sphinx configuration of the cavityrom documentation.

Build: ``pip install ".[docs]" && python -m sphinx -W -b html docs docs/_build/html``.
The API reference (``api.md``) and the configuration reference (``guide/config_keys.md``) are
generated here at the start of the build from the code's own declarations
(:data:`cavityrom.api.SECTIONS`, :func:`cavityrom.config.describe_keys`), so they cannot drift.
The gallery (``gallery/``) holds the notebooks executed (``notebooks/gallery.py``): the copies the
test suite kept (``$CAVITYROM_EXECUTED_NOTEBOOKS``, default ``docs/_build/executed``) when their
cells are the notebook's, else executed here, so that CI runs each notebook once.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "notebooks"))

import cavityrom  # noqa: E402
from cavityrom.api import SECTIONS  # noqa: E402

project = "cavityrom"
author = "the cavityrom developers"
copyright = "2026, the cavityrom developers"
release = cavityrom.__version__

extensions = ["myst_nb", "sphinx.ext.autodoc", "numpydoc", "sphinx.ext.mathjax"]
exclude_patterns = ["_build", "_data"]
# the gallery's notebooks arrive executed (_gallery below); a failing cell fails the build there
nb_execution_mode = "off"
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]
html_theme = "furo"
html_title = "cavityrom"
html_static_path = ["_static"]
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set = set()
autodoc_typehints = "none"
suppress_warnings = ["myst.header"]


def _api_page() -> str:
    lines = ["# API reference", "",
             "The curated public API (`cavityrom.api.CURATED`): the functions a script starts "
             "from, by stage. Every one documents each parameter and its value "
             "(`tests/test_docstrings.py`).", ""]
    for heading, names in SECTIONS.items():
        lines += [f"## {heading}", ""]
        for name in names:
            lines += ["```{eval-rst}", f".. autofunction:: {name}", "```", ""]
    return "\n".join(lines)


def _config_page() -> str:
    """One table per config section: every key's allowed values (type, unit, range) from its
    declaration and its value in the built-in TESLA config."""
    import json

    from cavityrom.config import allowed_values, default_config, key_specs

    defaults = default_config().to_dict()
    sections: dict[str, list[str]] = {}
    for spec in key_specs():
        node = defaults
        for part in spec.key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        value = json.dumps(node) if node is not None else ""
        row = f"| `{spec.key}` | {allowed_values(spec)} | `{value}` | {spec.bound.doc} |"
        sections.setdefault(spec.key.split(".")[0], []).append(row.replace("\n", " "))
    out = ["# Configuration keys", "",
           "Every key of the config, generated at build time from its declaration in "
           "`cavityrom/config.py` (allowed values with the unit) and its value in the built-in "
           "TESLA config (`cavityrom/default.toml`). `cavityrom config --schema` prints the same "
           "rules as a JSON Schema, `cavityrom config --show` the effective config.", ""]
    for name, rows in sections.items():
        out += [f"## `[{name}]`", "", "| key | allowed | built-in value | meaning |",
                "|---|---|---|---|", *rows, ""]
    return "\n".join(out)


def _cell(value) -> str:
    text = f"{value:.3g}" if isinstance(value, float) else str(value)
    return text.replace("|", "\\|").replace("\n", " ")


def _verification_page() -> str:
    """The rows the test suite's passing tests recorded (``verification`` fixture in
    ``tests/conftest.py``), in the order of their test ids."""
    import json

    path = Path(os.environ.get("CAVITYROM_VERIFICATION_OUT") or HERE / "_data" / "verification_tests.json")
    rows = json.loads(path.read_text(encoding="utf-8"))["rows"]
    out = ["| what | oracle | asserted | measured | test |", "|---|---|---|---|---|"]
    for row in rows:
        test = row["test"].replace("tests/", "", 1)
        out.append("| " + " | ".join(_cell(row[k]) for k in ("what", "oracle", "asserted", "measured"))
                   + f" | `{_cell(test)}` |")
    return "\n".join(out) + "\n"


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def _gallery() -> None:
    """``gallery/``: every notebook executed, and a page listing them."""
    import gallery
    import nbformat

    kept = Path(os.environ.get(gallery.KEEP_ENV) or HERE / "_build" / "executed")
    out = HERE / "gallery"
    out.mkdir(exist_ok=True)
    for name in gallery.NAMES:
        nb = gallery.kept_copy(name, kept)
        if nb is None:
            with tempfile.TemporaryDirectory() as work:
                nb, _ = gallery.execute(name, Path(work))
        _write(out / name, nbformat.writes(nb) + "\n")
    _write(out / "index.md", "\n".join([
        "# Gallery", "",
        "The notebooks of `notebooks/`, executed. Each runs top to bottom in a fresh kernel and "
        "asserts its numbers; the test suite executes the same notebooks the same way "
        "(`notebooks/gallery.py`), on a coarse cavity where the notebook allows one.", "",
        "```{toctree}", ":maxdepth: 1", "", *[Path(n).stem for n in gallery.NAMES], "```", ""]))


_write(HERE / "api.md", _api_page())
_write(HERE / "_data" / "verification_tests.md", _verification_page())
_write(HERE / "guide" / "config_keys.md", _config_page())
_gallery()
