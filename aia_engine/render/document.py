"""A report as a list of blocks, laid out once and drawn by each format (markdown.document,
html.document). Text in a block is plain: each format escapes it as it draws it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True)
class Paragraph:
    text: str
    warning: bool = False  # stands out: bold in Markdown, a warning box in HTML


@dataclass(frozen=True)
class Table:
    header: list[str]
    rows: list[list[str]]
    numeric_from: int = 1  # columns from here on are numbers, aligned right
    total_last: bool = False  # the last row is a total (bold in HTML)


@dataclass(frozen=True)
class Bullets:
    items: list[str]


@dataclass(frozen=True)
class Figures:
    """SVG figures with their captions, side by side where there are several (HTML only:
    Markdown leaves them out)."""

    items: list[tuple[str, str]]  # (svg, caption)


Block = Heading | Paragraph | Table | Bullets | Figures
