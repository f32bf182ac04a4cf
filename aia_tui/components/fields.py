"""Text fields that apply keys in the order they were typed, and a field for a bounded count."""

from __future__ import annotations

from textual import events
from textual.widgets import Input


class OrderedInput(Input):
    """An ``Input`` whose own editing keys (backspace, delete, arrows, home, …) take effect in
    the order they were typed.

    Textual's ``Input`` (8.2) inserts a printable character in its key handler, but leaves a
    bound key to the app, which runs the binding only once the key event has bubbled up to it.
    When one terminal read carries a backspace and a character (``"\\x7f9"``: fast typing, a
    slow machine, an SSH connection), the character lands first and the backspace deletes it,
    so both seem lost (textual#6605). Running the field's own bindings here, in the handler
    that inserts characters, keeps every key in its place. Priority bindings (ctrl+q) are the
    app's and never reach a widget, so nothing else changes.
    """

    async def _on_key(self, event: events.Key) -> None:
        for binding in self._bindings.key_to_bindings.get(event.key, ()):
            if not binding.priority and await self.app.run_action(binding.action, self):
                event.stop()
                event.prevent_default()
                return
        await super()._on_key(event)


class CountField(OrderedInput):
    """A whole number from ``low`` (1 unless given) to ``high``: whatever would make the text
    anything else, typed or pasted, is refused at once and the field says what it takes.

    Each edit is checked on the text it would give, by its length before anything else, so a
    pasted megabyte costs no more than a key (Textual's ``type="integer"`` checks with a regular
    expression that backtracks without end on a long run of digits followed by a letter).
    """

    def __init__(self, value: int | str, high: int, label: str, low: int = 1, help: str = "", **kwargs) -> None:
        super().__init__(str(value), **kwargs)
        self.low, self.high, self.label = low, high, label
        self.tooltip = f"{help}\n{self.rule}" if help else self.rule

    @property
    def rule(self) -> str:
        return f"{self.label}: a whole number from {self.low} to {self.high}"

    def accepts(self, text: str) -> bool:
        """Whether ``text`` may stand in the field: empty (while editing), a count in range, or
        the start of one (a ``low`` of 10 lets "1" be typed on the way to "12")."""
        return text == "" or count_in_range(text, self.high, min(self.low, 1)) is not None

    def replace(self, text: str, start: int, end: int) -> None:
        value = self.value
        start, end = sorted((max(0, start), min(len(value), end)))
        if self.accepts(f"{value[:start]}{text}{value[end:]}"):
            super().replace(text, start, end)
        else:
            self.restricted()

    def restricted(self) -> None:
        self.app.bell()
        self.notify(self.rule, severity="warning", timeout=3, markup=False)

    @property
    def count(self) -> int | None:
        """The number in the field, or None when it holds none in range."""
        return count_in_range(self.value, self.high, self.low)


def count_in_range(text: str, high: int, low: int = 1) -> int | None:
    """``text`` as a whole number from ``low`` to ``high`` (ASCII digits, no sign, no leading
    zero, no spaces), or None. The length is checked before the text is converted."""
    if not 0 < len(text) <= len(str(high)) or not (text.isascii() and text.isdigit()):
        return None
    if text[0] == "0" and text != "0":
        return None
    number = int(text)
    return number if low <= number <= high else None
