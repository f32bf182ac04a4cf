"""Every key, discoverable: the help screen and the command palette both list the bindings of
the screen in use, so they can never drift from what the keys really do."""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.command import DiscoveryHit, Hit, Hits, Provider
from textual.containers import VerticalScroll
from textual.dom import DOMNode
from textual.screen import ModalScreen, Screen
from textual.widgets import Static

from aia_tui.components.fills_terminal import FillsTerminal


@dataclass(frozen=True)
class KeyAction:
    keys: str  # as displayed, e.g. "w / ↑"
    description: str
    action: str
    node: DOMNode


_GENERIC = {b.action for b in Screen.BINDINGS if isinstance(b, Binding)}  # focus moves, copy: not ours


def _every_binding(screen: Screen):
    """(key, binding, node) for every binding of the screen and the app, usable now or not: the
    help lists the take-over key even between episodes, when the footer does not offer it."""
    for node, bindings in screen._modal_binding_chain:
        for key, binding in bindings:
            yield key, binding, node


def key_actions(screen: Screen, every: bool = False) -> list[KeyAction]:
    """The screen's (and the app's) bindings with a description, keys of one action together:
    those usable now (the command palette runs them), or ``every`` one (the help)."""
    grouped: dict[tuple[int, str], tuple[list[str], Binding, DOMNode]] = {}
    if every:
        found = _every_binding(screen)
    else:
        found = ((key, a.binding, a.node) for key, a in screen.active_bindings.items())
    for key, binding, node in found:
        if not binding.description or binding.action in _GENERIC:
            continue
        keys, _, _ = grouped.setdefault((id(node), binding.action), ([], binding, node))
        shown = screen.app.get_key_display(Binding(key, binding.action))
        if shown not in keys:
            keys.append(shown)
    return [KeyAction(" / ".join(keys), binding.tooltip or binding.description, binding.action, node)
            for keys, binding, node in grouped.values()]


class HelpScreen(FillsTerminal, ModalScreen[None]):
    """The keys of the screen it was opened from, with what each does."""

    BINDINGS = [Binding("escape,f1,question_mark,q", "dismiss", "Close help")]

    def __init__(self, title: str, intro: str, actions: list[KeyAction]) -> None:
        super().__init__()
        self.title_text, self.intro, self.actions = title, intro, actions

    def compose(self) -> ComposeResult:
        width = max((len(a.keys) for a in self.actions), default=4)
        rows = Text()
        for a in self.actions:
            rows.append(f"{a.keys:>{width}}", "bold")
            rows.append(f"  {a.description}\n")
        rows.rstrip()
        with VerticalScroll(id="help-box") as box:
            box.border_title = f"Help · {self.title_text}"
            box.border_subtitle = "esc to close"
            yield Static(self.intro, id="help-intro")
            yield Static(rows, id="help-keys")


class KeysProvider(Provider):
    """Command palette entries for every described key of the current screen."""

    def _commands(self) -> list[KeyAction]:
        return key_actions(self.screen)

    def _run(self, action: KeyAction) -> None:
        self.app.call_later(partial(self.app.run_action, action.action, action.node))

    async def discover(self) -> Hits:
        for action in self._commands():
            yield DiscoveryHit(action.description, partial(self._run, action), help=f"key: {action.keys}")

    async def search(self, query: str) -> Hits:
        matcher = self.matcher(query)
        for action in self._commands():
            score = matcher.match(action.description)
            if score > 0:
                yield Hit(score, matcher.highlight(action.description), partial(self._run, action), help=f"key: {action.keys}")
