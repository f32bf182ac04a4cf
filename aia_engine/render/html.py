"""HTML: untrusted text and attribute values escaped, and tables."""

from __future__ import annotations

import html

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
