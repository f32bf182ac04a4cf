"""Untrusted text (session names, task labels, notes, engine output) made safe to display.

Both forms escape with the CLI's escaper (``aia_engine.text.visible``), so the app and the
command line show the same text the same way: terminal controls, bidirectional overrides
(U+202E) and other invisible format characters appear as escapes (``\\x1b``, ``\\u202e``),
never raw.
"""

from __future__ import annotations

from aia_engine.text import visible


def one_line(text: object) -> str:
    """A name or label: every control, format and separator character escaped, newlines too,
    so a name can neither cut a table row nor turn the text after it around."""
    return visible(text)


def plain(text: object) -> str:
    """A message of one or more lines: as ``one_line``, but its newlines kept."""
    return "\n".join(visible(line) for line in str(text).split("\n"))


def markup_safe(text: object) -> str:
    """``text`` ready to be placed inside Textual markup: no control characters, and every
    square bracket escaped. (``markup.escape`` leaves brackets that do not look like tags,
    such as "[31m", and those can swallow the escapes after them.) A trailing backslash gets
    a zero-width space after it, or it would escape the tag that follows."""
    safe = plain(text).replace("[", "\\[")
    return safe + "\N{ZERO WIDTH SPACE}" if safe.endswith("\\") else safe
