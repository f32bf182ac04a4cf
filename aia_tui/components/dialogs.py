"""Small modal screens: quit confirmation, the engine died, terminal too small."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.geometry import Size
from textual.screen import ModalScreen
from textual.widgets import Button, Static

from aia_tui.components.fills_terminal import FillsTerminal
from aia_tui.safe_text import markup_safe, one_line

TIGHT_WIDTH, TIGHT_HEIGHT = 40, 10  # below this the too-small message drops its frame for room


class QuitScreen(FillsTerminal, ModalScreen[bool]):
    """Quit only on a second, deliberate key: y (or enter on "Quit")."""

    BINDINGS = [Binding("y", "answer(True)", "Quit"), Binding("n,escape", "answer(False)", "Stay")]

    def __init__(self, detail: str) -> None:
        super().__init__()
        self.detail = detail

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog", classes="dialog"):
            yield Static("[b]Quit AIA Studio?[/b]", classes="dialog-title")
            yield Static(self.detail)
            with Horizontal(classes="dialog-buttons"):
                yield Button("Quit (y)", variant="error", id="yes")
                yield Button("Stay (n)", variant="primary", id="no")

    def on_mount(self) -> None:
        self.query_one("#no", Button).focus()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id == "yes")

    def action_answer(self, answer: bool) -> None:
        self.dismiss(answer)


class EngineDiedScreen(FillsTerminal, ModalScreen[str]):
    """The engine process ended unexpectedly: what it said last, and what to do next.

    Dismisses with "resume", "start" or "quit".
    """

    BINDINGS = [
        Binding("r", "choose('resume')", "Resume the session"),
        Binding("s,escape", "choose('start')", "Start screen"),
        Binding("ctrl+q", "choose('quit')", "Quit"),
    ]

    def __init__(self, summary: str, stderr_tail: str, session: str | None) -> None:
        super().__init__()
        self.summary, self.stderr_tail, self.session = summary, stderr_tail, session
        self.can_resume = bool(session)

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog", classes="dialog -error"):
            yield Static("[b]The engine stopped[/b]", classes="dialog-title")
            yield Static(markup_safe(self.summary))
            yield Static(markup_safe(self.stderr_tail or "(it printed nothing)"), id="engine-tail")
            kept = "Everything saved so far is kept: resuming carries on from the last saved episode."
            if self.session:
                kept += f" Later: aia teach --resume {one_line(self.session)}"
            yield Static(markup_safe(kept))
            with Horizontal(classes="dialog-buttons"):
                if self.can_resume:
                    yield Button("Resume (r)", variant="primary", id="resume")
                yield Button("Start screen (s)", id="start")
                yield Button("Quit (ctrl+q)", variant="error", id="quit")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.dismiss(event.button.id)

    def action_choose(self, choice: str) -> None:
        if choice != "resume" or self.can_resume:
            self.dismiss(choice)


class TooSmallScreen(FillsTerminal, ModalScreen[None]):
    """Covers everything while the terminal is below the size the layout needs.

    The app tells it each new size (``show``); its message wraps to whatever room there is.
    ctrl+q is the app's own binding (quit, asking first).
    """

    def __init__(self, need: tuple[int, int], size: Size) -> None:
        super().__init__()
        self.need, self.terminal = need, size

    def compose(self) -> ComposeResult:
        yield Static(self._message(), id="too-small")

    def on_mount(self) -> None:
        self.show(self.terminal)

    def on_screen_resume(self) -> None:
        """Back on top after a dialog that covered it: the terminal may have grown meanwhile."""
        if self.app.size.width >= self.need[0] and self.app.size.height >= self.need[1]:
            self.dismiss()
        else:
            self.show(self.app.size)

    def show(self, size: Size) -> None:
        self.terminal = size
        message = self.query_one("#too-small", Static)
        message.set_class(size.width < TIGHT_WIDTH or size.height < TIGHT_HEIGHT, "-tight")
        message.update(self._message())

    def _message(self) -> str:
        width, height = self.terminal
        need_w, need_h = self.need
        if width < TIGHT_WIDTH or height < TIGHT_HEIGHT:
            return f"{width}×{height} is too small; AIA Studio needs {need_w}×{need_h}. ctrl+q quits."
        return (f"The terminal is {width}×{height}; AIA Studio needs at least {need_w}×{need_h}. "
                "Enlarge the window (or make the font smaller). ctrl+q quits.")
