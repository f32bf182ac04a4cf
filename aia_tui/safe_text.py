"""Untrusted text (session names, task labels, notes, engine output) made safe to display."""

from __future__ import annotations

import re

_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def plain(text: object) -> str:
    """``text`` without terminal control characters (newlines and tabs are kept)."""
    return _CONTROL.sub("\N{REPLACEMENT CHARACTER}", str(text))


def markup_safe(text: object) -> str:
    """``text`` ready to be placed inside Textual markup: no control characters, and every
    square bracket escaped. (``markup.escape`` leaves brackets that do not look like tags,
    such as "[31m", and those can swallow the escapes after them.) A trailing backslash gets
    a zero-width space after it, or it would escape the tag that follows."""
    safe = plain(text).replace("[", "\\[")
    return safe + "\N{ZERO WIDTH SPACE}" if safe.endswith("\\") else safe
