"""Untrusted text (session names, task labels, notes, engine output) made safe to display."""

from __future__ import annotations

import re

from rich.markup import escape

_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def plain(text: object) -> str:
    """``text`` without terminal control characters (newlines and tabs are kept)."""
    return _CONTROL.sub("\N{REPLACEMENT CHARACTER}", str(text))


def markup_safe(text: object) -> str:
    """``text`` ready to be placed inside Rich/Textual markup: no control characters, literal
    square brackets."""
    return escape(plain(text))
