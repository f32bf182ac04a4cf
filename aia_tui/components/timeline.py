"""The control timeline of an episode: one coloured cell per step (or per group of steps when
the episode is longer than the widget is wide), with a legend and an optional cursor."""

from __future__ import annotations

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from aia_tui.sessions import AGENT, BAD, CONTROL_KINDS, DEMO, IDLE, OPERATOR

# When a cell stands for several steps it shows the one that matters most to a reviewer.
_PRIORITY = {BAD: 4, OPERATOR: 3, IDLE: 2, AGENT: 1, DEMO: 0}
_LABELS = {AGENT: "agent", OPERATOR: "you", IDLE: "idle (you, no motion)", BAD: "marked bad", DEMO: "demo"}
_BLOCK, _CURSOR = "\u2588", "\u25b2"


def bucket(kinds: list[str], width: int) -> list[str]:
    """``kinds`` shrunk to at most ``width`` cells, each the most notable kind of its steps."""
    if len(kinds) <= width:
        return list(kinds)
    out = []
    for i in range(width):
        group = kinds[i * len(kinds) // width : (i + 1) * len(kinds) // width] or [kinds[-1]]
        out.append(max(group, key=lambda kind: _PRIORITY.get(kind, -1)))
    return out


class ControlTimeline(Widget):
    """Who acted at each step: agent / you / idle / bad (and demo in reviews)."""

    COMPONENT_CLASSES = {f"timeline--{kind}" for kind in CONTROL_KINDS} | {"timeline--none", "timeline--cursor"}

    cursor: reactive[int | None] = reactive(None)

    def __init__(self, legend: tuple[str, ...] = (AGENT, OPERATOR, IDLE, BAD), **kwargs) -> None:
        super().__init__(**kwargs)
        self.kinds: list[str] = []
        self.expected = 0  # the episode's step limit, to show how much is left
        self.legend = legend

    def reset(self, expected: int = 0) -> None:
        self.kinds, self.expected, self.cursor = [], expected, None
        self.refresh()

    def set_kinds(self, kinds: list[str]) -> None:
        self.kinds = list(kinds)
        self.refresh()

    def extend(self, kinds: list[str]) -> None:
        self.kinds.extend(kinds)
        self.refresh()

    def render(self) -> Text:
        width = max(1, self.content_size.width)
        padded = self.kinds + [""] * max(0, self.expected - len(self.kinds))  # "" = not yet
        total = len(padded)
        cells = bucket(padded, width)
        text = Text(no_wrap=True, overflow="crop")
        for kind in cells:
            text.append(_BLOCK, self.get_component_rich_style(f"timeline--{kind or 'none'}"))
        text.append("\n")
        if self.cursor is not None and total:
            position = min(width - 1, self.cursor * min(width, total) // total)
            text.append(" " * position + _CURSOR, self.get_component_rich_style("timeline--cursor"))
        else:
            for kind in self.legend:
                text.append(_BLOCK, self.get_component_rich_style(f"timeline--{kind}"))
                text.append(f" {_LABELS[kind]}  ")
        return text


def timeline_text(kinds: list[str], width: int, colours: dict[str, str]) -> Text:
    """A one-line timeline for table cells (``colours``: kind -> colour, from the theme)."""
    text = Text(no_wrap=True, overflow="crop")
    for kind in bucket(kinds, width):
        text.append(_BLOCK, colours.get(kind, ""))
    return text
