"""HTML: untrusted text and attribute values escaped, tables, and a report's blocks."""

from __future__ import annotations

import html

from aia_engine.render.document import Block, Bullets, Heading, Paragraph, Table
from aia_engine.text import visible


def escape(text) -> str:
    """Text safe as HTML or SVG (XML) content or a quoted attribute value: & < > " ' escaped,
    control characters shown as escapes (raw ones are not even well-formed XML)."""
    return html.escape(visible(text), quote=True)


def table(
    header: list[str], rows: list[list[str]], numeric_from: int = 1, total_last: bool = False
) -> str:
    """A table of plain-text cells (escaped here); columns from ``numeric_from`` on are numbers
    (class "n"); ``total_last``: the last row is a total (class "total")."""
    head = "".join(f"<th>{escape(c)}</th>" for c in header)
    body = []
    for i, row in enumerate(rows):
        cls = ' class="total"' if total_last and i == len(rows) - 1 else ""
        cells = "".join(
            f'<td class="n">{escape(c)}</td>' if j >= numeric_from else f"<td>{escape(c)}</td>"
            for j, c in enumerate(row)
        )
        body.append(f"<tr{cls}>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def document(blocks: list[Block]) -> str:
    """The blocks as the elements of a page's body, one a line."""
    return "\n".join(_element(block) for block in blocks)


def _element(block: Block) -> str:
    if isinstance(block, Heading):
        return f"<h{block.level}>{escape(block.text)}</h{block.level}>"
    if isinstance(block, Paragraph):
        return f'<p class="{"warn" if block.warning else "note"}">{escape(block.text)}</p>'
    if isinstance(block, Table):
        return table(block.header, block.rows, block.numeric_from, block.total_last)
    if isinstance(block, Bullets):
        return "<ul>" + "".join(f"<li>{escape(item)}</li>" for item in block.items) + "</ul>"
    figures = "".join(
        f'<figure>{svg}<figcaption class="note">{escape(caption)}</figcaption></figure>'
        for svg, caption in block.items
    )
    return f'<div class="charts">{figures}</div>' if len(block.items) > 1 else figures
