"""Untrusted text (session names, notes, labels, file names, messages) made safe to print."""

from __future__ import annotations


def visible(text) -> str:
    """Control, format and separator characters shown as escapes (\\x1b), never emitted raw."""
    return "".join(
        ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in str(text)
    )
