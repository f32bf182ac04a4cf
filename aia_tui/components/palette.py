"""Textual's command palette, as a screen of this app: it fills the terminal too, so it drops
the stale Resizes that the app's own screens drop (aia_tui.components.fills_terminal)."""

from __future__ import annotations

from textual.command import CommandPalette

from aia_tui.components.fills_terminal import FillsTerminal


class Palette(FillsTerminal, CommandPalette):
    """The palette of commands, and of themes ("Change theme" in it opens one of those)."""
