"""Markdown: untrusted text shown literally, tables, and a report's blocks."""

from __future__ import annotations

import re

from aia_engine.render.document import Block, Bullets, Heading, Paragraph, Table
from aia_engine.text import visible

# Characters that could make untrusted text into markup, links or raw HTML, or break a table
# row; an underscore only where it can start or end emphasis (not inside a word: push_button).
SPECIAL = re.compile(r"[\\`*\[\]<>|&~]|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")


def escape(text) -> str:
    """Text as Markdown shows it literally: no emphasis, links, HTML or broken table cells;
    control characters shown as escapes."""
    return SPECIAL.sub(lambda m: "\\" + m.group(), visible(text))


def table(header: list[str], rows: list[list[str]], numeric_from: int = 1) -> str:
    """A table of plain-text cells (escaped here); columns from ``numeric_from`` on align right."""
    align = ["---" if i < numeric_from else "---:" for i in range(len(header))]
    lines = [header, align, *rows]
    return "\n".join(
        "| " + " | ".join(cell if line is align else escape(cell) for cell in line) + " |"
        for line in lines
    )


def document(blocks: list[Block]) -> str:
    """The blocks as Markdown, a blank line between them; figures left out."""
    parts = []
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"{'#' * block.level} {escape(block.text)}")
        elif isinstance(block, Paragraph):
            parts.append(f"**{escape(block.text)}**" if block.warning else escape(block.text))
        elif isinstance(block, Table):
            parts.append(table(block.header, block.rows, block.numeric_from))
        elif isinstance(block, Bullets):
            parts.append("\n".join(f"- {escape(item)}" for item in block.items))
    return "\n\n".join(parts) + "\n"
