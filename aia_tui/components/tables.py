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


def fit_columns(columns: Sequence[tuple[int, int]], room: int, padding: int, leave_out: Sequence[int] = ()) -> list[int]:
    """Widths for columns of (wanted, least) cells, each with ``padding`` cells around it, in
    ``room`` cells: while even their least widths do not fit, the columns of ``leave_out`` (by
    index, in the order given) are left out one by one (width 0); the rest share what is left
    as ``fit_widths`` shares it."""
    kept = list(range(len(columns)))
    for index in leave_out:
        if sum(min(columns[k]) + padding for k in kept) <= room:
            break
        kept.remove(index)
    fitted = fit_widths([columns[k] for k in kept], room - padding * len(kept))
    widths = [0] * len(columns)
    for k, width in zip(kept, fitted):
        widths[k] = width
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

    ``columns``: (label, wanted width, least width); ``leave_out``: the labels of columns that
    may be left out, first to go first, where even the least widths do not fit (elsewhere on the
    screen must say what they would have). The rows come from ``rows(widths)``, all of a row's
    cells, so that a cell drawn to a width (a control timeline) is drawn to the width its column
    has; a left-out column has width 0 and its cells are not shown.
    """

    def __init__(self, columns: Sequence[tuple[str, int, int]], leave_out: Sequence[str] = (), **kwargs) -> None:
        super().__init__(**kwargs)
        self.column_specs = list(columns)
        labels = [label for label, _, _ in self.column_specs]
        self.leave_out = [labels.index(label) for label in leave_out]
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
        if self.size.width == 0:
            return [wanted for _, wanted, _ in self.column_specs]
        return fit_columns([(wanted, least) for _, wanted, least in self.column_specs],
                           self.size.width - self.styles.scrollbar_size_vertical, 2 * self.cell_padding, self.leave_out)

    def _lay_out(self, widths: list[int]) -> None:
        row = self.cursor_row
        self.widths = widths
        self.clear(columns=True)
        shown = [k for k, width in enumerate(widths) if width > 0 or k not in self.leave_out]
        for k in shown:
            self.add_column(self.column_specs[k][0], width=widths[k])
        for cells, key in self._rows(widths):
            self.add_row(*(cells[k] for k in shown), key=key)
        if self.row_count:
            self.move_cursor(row=min(row, self.row_count - 1), animate=False, scroll=True)
