"""Tables whose columns share out the width the terminal gives them."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from rich.cells import cell_len, get_character_cell_size
from textual.widgets import DataTable

Rows = list[tuple[Sequence, str | None]]  # each row's cells and its key


def fit_widths(columns: Sequence[tuple[int, int]], room: int) -> list[int]:
    """Widths for columns of (wanted, least) cells so that they fill at most ``room`` cells:
    while they are too wide, the column with the most to spare gives up a cell (the first of
    equals). Never below a column's least; if even those do not fit, the table scrolls."""
    widths = [wanted for wanted, _ in columns]
    least = [min(low, wanted) for wanted, low in columns]
    while sum(widths) > room:
        spare = [w - low for w, low in zip(widths, least)]
        most = max(spare, default=0)
        if most <= 0:
            break
        widths[spare.index(most)] -= 1
    return widths


def fit_tail(text: str, width: int) -> str:
    """``text`` in at most ``width`` cells: when it is longer its start gives way to "…", since
    the end of a path is what names it."""
    if cell_len(text) <= width:
        return text
    room, cut = width - 1, len(text)
    while cut > 0 and get_character_cell_size(text[cut - 1]) <= room:
        room -= get_character_cell_size(text[cut - 1])
        cut -= 1
    return "…" + text[cut:] if width > 0 else ""


class FittedTable(DataTable):
    """A ``DataTable`` that lays its columns out again for each size it is given.

    ``columns``: (label, wanted width, least width). The rows come from ``rows(widths)``, so
    that a cell drawn to a width (a control timeline) is drawn to the width its column has.
    """

    def __init__(self, columns: Sequence[tuple[str, int, int]], **kwargs) -> None:
        super().__init__(**kwargs)
        self.column_specs = list(columns)
        self.widths: list[int] = []
        self._rows: Callable[[list[int]], Rows] = lambda widths: []

    def show(self, rows: Callable[[list[int]], Rows]) -> None:
        """Replace the rows (the cursor stays on the same row number where it can)."""
        self._rows = rows
        self._lay_out(self._fitted())

    def on_mount(self) -> None:
        self._lay_out(self._fitted())

    def on_resize(self) -> None:
        widths = self._fitted()
        if widths != self.widths:
            self._lay_out(widths)

    def _fitted(self) -> list[int]:
        room = self.size.width - self.styles.scrollbar_size_vertical - 2 * self.cell_padding * len(self.column_specs)
        if self.size.width == 0:
            return [wanted for _, wanted, _ in self.column_specs]
        return fit_widths([(wanted, least) for _, wanted, least in self.column_specs], room)

    def _lay_out(self, widths: list[int]) -> None:
        row = self.cursor_row
        self.widths = widths
        self.clear(columns=True)
        for (label, _, _), width in zip(self.column_specs, widths):
            self.add_column(label, width=width)
        for cells, key in self._rows(widths):
            self.add_row(*cells, key=key)
        if self.row_count:
            self.move_cursor(row=min(row, self.row_count - 1), animate=False, scroll=True)
