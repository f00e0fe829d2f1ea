"""The shared report renderer (``eval.reports.render``): Markdown and self-contained HTML from one
list of blocks, with the same escaping."""

from __future__ import annotations

import base64

from eval.reports.render import (
    Bullets,
    Code,
    Figure,
    Heading,
    Para,
    Table,
    render_html,
    render_markdown,
)

PNG = base64.b64decode(  # a 1x1 transparent PNG
    "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAQAAAC1HAwCAAAAC0lEQVR42mNkYAAAAAYAAjCB0C8AAAAASUVORK5CYII=")

BLOCKS = [
    Heading("Peaks"),
    Para("The **largest** `|theta + 90 deg|` <per body>."),
    Table(["body", "peak |theta + 90 deg| [deg]"], [["payload", "45.2"], ["a|b", "-1.0"]]),
    Bullets(["**Fig. 6.** within 0.5 s", "x < y & z"]),
    Figure("f.png", "The gust response (open loop). As Fig. 3"),
    Code("python -m eval.paper --out <dir>"),
]


def test_markdown_escapes_pipes_in_table_cells_only():
    text = render_markdown("Report", BLOCKS)
    assert "| body | peak \\|theta + 90 deg\\| [deg] |" in text
    assert "| a\\|b | -1.0 |" in text
    assert "`|theta + 90 deg|`" in text  # a paragraph is left as written
    assert "- **Fig. 6.** within 0.5 s\n- x < y & z\n" in text
    assert "![The gust response](f.png)" in text


def test_html_is_self_contained_and_escaped(tmp_path):
    (tmp_path / "f.png").write_bytes(PNG)
    page = render_html("Report", BLOCKS, tmp_path)
    assert "<th>peak |theta + 90 deg| [deg]</th>" in page
    assert "&lt;per body&gt;" in page and "<b>largest</b>" in page
    assert "<code>|theta + 90 deg|</code>" in page
    assert "<ul><li><b>Fig. 6.</b> within 0.5 s</li><li>x &lt; y &amp; z</li></ul>" in page
    assert "data:image/png;base64," + base64.b64encode(PNG).decode() in page
    assert "<script" not in page and "http" not in page.replace("http-equiv", "")
    assert "&lt;dir&gt;" in page


def test_every_markdown_table_is_written_by_one_function():
    from eval.reports.render import markdown_row, markdown_separator, markdown_table

    assert markdown_table(["a", "b"], [["1", "x|y"]]) == ["| a | b |", "|---|---|",
                                                          "| 1 | x\\|y |"]
    assert markdown_separator(3) == "|---|---|---|" and markdown_row(["c"]) == "| c |"
