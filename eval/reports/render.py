"""One renderer for the reports (``eval.reports``, ``eval.paper``): a document is a list of blocks
(headings, paragraphs, tables, figures, code, bullet lists) rendered to Markdown and to a
self-contained HTML page, so both always say the same thing and escape the same way (a literal
``|`` in a table cell, HTML special characters; `code` and **bold** spans in both)."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Heading:
    text: str
    level: int = 2


@dataclass
class Para:
    text: str


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]


@dataclass
class Figure:
    path: str  # relative to the report folder
    caption: str


@dataclass
class Code:
    text: str


@dataclass
class Bullets:
    items: list[str]


Block = Heading | Para | Table | Figure | Code | Bullets


def render_markdown(title: str, blocks: list[Block]) -> str:
    """The document as Markdown; figures are links to the PNG files beside it."""
    out = [f"# {title}", ""]
    for b in blocks:
        if isinstance(b, Heading):
            out += ["#" * b.level + " " + b.text, ""]
        elif isinstance(b, Para):
            out += [b.text, ""]
        elif isinstance(b, Table):
            out += markdown_table(b.header, b.rows) + [""]
        elif isinstance(b, Figure):
            out += [f"![{_alt(b.caption)}]({b.path})", "", f"*{b.caption}*", ""]
        elif isinstance(b, Code):
            out += ["```", b.text, "```", ""]
        elif isinstance(b, Bullets):
            out += [f"- {item}" for item in b.items] + [""]
    return "\n".join(out)


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table's lines: the header, the separator and the rows (every report's tables
    are written by this)."""
    return [markdown_row(header), markdown_separator(len(header)),
            *(markdown_row(row) for row in rows)]


def markdown_separator(columns: int) -> str:
    """The line under a Markdown table's header."""
    return "|" + "|".join("---" for _ in range(columns)) + "|"


def markdown_row(cells: list[str]) -> str:
    """A table row; a literal | inside a cell (|wind|, |lateral speed|) is escaped."""
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1100px; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { margin-top: 1.8em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.6em; text-align: left; }
th { background: #f3f3f3; } td.num { text-align: right; white-space: nowrap; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #444; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; white-space: pre-wrap; }
"""


def render_html(title: str, blocks: list[Block], folder: Path) -> str:
    """The document as one self-contained HTML page: the figures (read from ``folder``) are
    embedded as base64 PNG data URIs; no script, no external resource."""
    e = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           '<link rel="icon" href="data:,">', f"<title>{e(title)}</title>",
           f"<style>{_CSS}</style>", "</head>", "<body>", f"<h1>{e(title)}</h1>"]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{e(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            out.append(f"<p>{_inline(b.text)}</p>")
        elif isinstance(b, Table):
            out.append("<table>")
            out.append("<tr>" + "".join(f"<th>{_inline(h)}</th>" for h in b.header) + "</tr>")
            out += ["<tr>" + "".join(f"<td{_numeric(c)}>{_inline(c)}</td>" for c in row)
                    + "</tr>" for row in b.rows]
            out.append("</table>")
        elif isinstance(b, Figure):
            data = base64.b64encode((folder / b.path).read_bytes()).decode("ascii")
            out.append(f'<figure><img src="data:image/png;base64,{data}" '
                       f'alt="{e(_alt(b.caption))}"><figcaption>{_inline(b.caption)}'
                       "</figcaption></figure>")
        elif isinstance(b, Code):
            out.append(f"<pre><code>{e(b.text)}</code></pre>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{_inline(item)}</li>" for item in b.items) + "</ul>")
    out += ["</body>", "</html>", ""]
    return "\n".join(out)


def _alt(caption: str) -> str:
    return caption.split(". ")[0].split(" (")[0]


def _numeric(cell: str) -> str:
    return ' class="num"' if cell[:1].isdigit() or cell[:1] in "-—" else ""


def _inline(text: str) -> str:
    """Markdown `code` and **bold** spans to HTML (everything else escaped)."""
    parts = html.escape(text).split("`")
    text = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    parts = text.split("**")
    return "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))
