"""Sphinx configuration of the cavityrom documentation.

Build: ``pip install ".[docs]" && python -m sphinx -W -b html docs docs/_build/html``.
The API reference (``api.md``) and the configuration reference (``guide/config_keys.md``) are
generated here at the start of the build from the code's own declarations
(:data:`cavityrom.api.SECTIONS`, :func:`cavityrom.config.describe_keys`), so they cannot drift.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))

import cavityrom  # noqa: E402
from cavityrom.api import SECTIONS  # noqa: E402

project = "cavityrom"
author = "the cavityrom developers"
copyright = "2026, the cavityrom developers"
release = cavityrom.__version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "numpydoc", "sphinx.ext.mathjax"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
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


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


_write(HERE / "api.md", _api_page())
_write(HERE / "guide" / "config_keys.md", _config_page())
