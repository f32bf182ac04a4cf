"""Screens that always fill the terminal, and so can tell a Resize the terminal has outgrown.

Textual posts each terminal resize to the top screen and to the screens that show through behind
it, and a screen laid out at a new size posts itself a Resize of that size. When the terminal is
resized again before a screen has taken the previous Resize (a loaded machine, a quick drag), the
screen can hold Resizes of two sizes at once; laying out at each one it posts itself another, and
the two chase each other forever: the app is busy and the terminal keeps the old picture. A screen
of this app is always the terminal's size, so a Resize of any other size is stale; dropping it
ends the chase before it starts. The newer Resize, of the terminal's size, is on its way.
"""

from __future__ import annotations

from textual import events
from textual.screen import Screen


class FillsTerminal:
    """Mixed into every screen of the app, before Textual's screen class."""

    def on_resize(self, event: events.Resize) -> None:
        if event.size != self.app.size:
            event.prevent_default()  # Textual's own handler, which lays the screen out, is skipped


class BlankScreen(FillsTerminal, Screen):
    """The screen at the bottom of the stack, under the one the app opens on."""
