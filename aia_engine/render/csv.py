"""CSV: a header and rows, an empty cell for a figure not there (None)."""

from __future__ import annotations

import csv
import io


def table(header, rows) -> str:
    """RFC 4180 quoting where a cell needs it, "\\n" line ends."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow(["" if value is None else value for value in row])
    return out.getvalue()
