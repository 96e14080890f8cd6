"""The run report: one Markdown file and one self-contained HTML file (figures embedded).

A report is a list of sections, each Markdown text plus figures. The Markdown links the PNG files
by relative path; the HTML embeds them as base64 data URIs so it can be mailed or archived alone.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> rep = Report("Demo", [Section("Numbers", "| a | b |\\n|---|---|\\n| 1 | 2 |")])
>>> md, html = rep.write(d)
>>> "<table>" in html.read_text()
True
"""

from __future__ import annotations

import base64
import html as html_lib
import os
from dataclasses import dataclass, field
from pathlib import Path

import markdown

from ._io import write_text

__all__ = ["Figure", "Section", "Report"]

_CSS = """
body { font-family: -apple-system, 'Segoe UI', Helvetica, Arial, sans-serif; max-width: 1100px;
       margin: 2em auto; padding: 0 1em; line-height: 1.45; color: #222; }
h1, h2, h3 { color: #123; } h2 { border-bottom: 1px solid #ccd; padding-bottom: .2em; margin-top: 2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbc; padding: .25em .6em; text-align: right; }
th { background: #eef; } td:first-child, th:first-child { text-align: left; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #555; } code { background: #f4f4f8; padding: 0 .2em; }
nav ul { columns: 2; }
"""


@dataclass
class Figure:
    """A PNG file and its caption."""

    path: Path
    caption: str = ""


@dataclass
class Section:
    """A report section: a title, Markdown text and figures shown after the text."""

    title: str
    text: str = ""
    figures: list[Figure] = field(default_factory=list)


@dataclass
class Report:
    """A titled list of sections that renders to ``report.md`` and ``report.html``."""

    title: str
    sections: list[Section]
    preamble: str = ""

    def figure_paths(self) -> list[Path]:
        return [fig.path for sec in self.sections for fig in sec.figures]

    def to_markdown(self, base: Path) -> str:
        """Markdown with figure links relative to ``base`` (the report's folder)."""
        lines = [f"# {self.title}", "", self.preamble, ""]
        for sec in self.sections:
            lines += [f"## {sec.title}", "", sec.text.strip(), ""]
            for fig in sec.figures:
                rel = Path(os.path.relpath(fig.path, base)).as_posix()
                lines += [f"![{fig.caption}]({rel})", "", f"*{fig.caption}*", ""]
        return "\n".join(lines).rstrip() + "\n"

    def to_html(self) -> str:
        """Self-contained HTML: the figures are embedded as base64 PNG data URIs."""
        md = markdown.Markdown(extensions=["tables", "fenced_code", "toc"])
        body = [f"<h1>{html_lib.escape(self.title)}</h1>", md.convert(self.preamble)]
        toc = "".join(f'<li><a href="#s{i}">{html_lib.escape(s.title)}</a></li>'
                      for i, s in enumerate(self.sections))
        body.append(f"<nav><ul>{toc}</ul></nav>")
        for i, sec in enumerate(self.sections):
            md.reset()
            body.append(f'<h2 id="s{i}">{html_lib.escape(sec.title)}</h2>')
            body.append(md.convert(sec.text.strip()))
            for fig in sec.figures:
                data = base64.b64encode(Path(fig.path).read_bytes()).decode()
                cap = html_lib.escape(fig.caption)
                body.append(f'<figure><img alt="{cap}" src="data:image/png;base64,{data}">'
                            f"<figcaption>{cap}</figcaption></figure>")
        return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<title>{html_lib.escape(self.title)}</title><style>{_CSS}</style></head>"
                f"<body>\n" + "\n".join(body) + "\n</body></html>\n")

    def write(self, out: Path) -> tuple[Path, Path]:
        """Write ``report.md`` and ``report.html`` into ``out`` (atomically); return both paths."""
        out = Path(out)
        missing = [str(p) for p in self.figure_paths() if not Path(p).is_file()]
        if missing:
            raise FileNotFoundError(f"report figures missing: {', '.join(missing)}")
        md_path = write_text(out / "report.md", self.to_markdown(out))
        html_path = write_text(out / "report.html", self.to_html())
        return md_path, html_path
