"""Hand-written SVG figures: a Fig. 7-style heatmap and per-round success curves.

Plain SVG 1.1 (rectangles, lines, polylines, circles, text; no scripts, fonts or external
references), on a white background so it reads in GitHub's light and dark themes. All text is
escaped.
"""

from __future__ import annotations

import math
from itertools import pairwise
from xml.sax.saxutils import escape, quoteattr

FONT = "Helvetica, Arial, sans-serif"
# A sequential scale (light yellow to dark blue), as colour stops from 0 to 1.
SCALE = (
    (0.0, (255, 255, 217)),
    (0.25, (199, 233, 180)),
    (0.5, (65, 182, 196)),
    (0.75, (34, 94, 168)),
    (1.0, (8, 29, 88)),
)
PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)


def colour(value: float) -> str:
    """The scale's colour at ``value`` in [0, 1]."""
    value = min(1.0, max(0.0, value))
    for (x0, c0), (x1, c1) in pairwise(SCALE):
        if value <= x1:
            t = (value - x0) / (x1 - x0)
            return "#" + "".join(f"{round(a + (b - a) * t):02x}" for a, b in zip(c0, c1))
    return "#" + "".join(f"{c:02x}" for c in SCALE[-1][1])


def text(
    x: float,
    y: float,
    content: str,
    size: int = 12,
    anchor: str = "start",
    fill: str = "#222",
    weight: str = "normal",
) -> str:
    return (
        f'<text x="{x:.1f}" y="{y:.1f}" font-size="{size}" text-anchor="{anchor}" fill="{fill}" '
        f'font-weight="{weight}">{escape(content)}</text>'
    )


def title_width(title: str) -> float:
    return 24 + 8.6 * len(title)  # bold 14 px


def document(width: float, height: float, title: str, body: list[str]) -> str:
    width = max(width, title_width(title))
    return (
        "\n".join(
            [
                (
                    f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
                    f'viewBox="0 0 {width:.0f} {height:.0f}" font-family={quoteattr(FONT)}>'
                ),
                f"<title>{escape(title)}</title>",
                f'<rect x="0" y="0" width="{width:.0f}" height="{height:.0f}" fill="#ffffff"/>',
                text(12, 22, title, 14, weight="bold"),
                *body,
                "</svg>",
            ]
        )
        + "\n"
    )


def heatmap_svg(title: str, rows: list[str], columns: list[str], cells: dict) -> str:
    """``cells[(row, column)] = (mean 0-1, paper percent or None)``; missing cells are grey."""
    left = 14 + 7 * max((len(r) for r in rows), default=4)
    width_of = [max(64, 7 * len(c) + 14) for c in columns]
    top, height = 60, 40
    body = []
    x = left
    for name, w in zip(columns, width_of):
        body.append(text(x + w / 2, top - 10, name, 12, "middle", weight="bold"))
        x += w
    for i, row in enumerate(rows):
        y = top + i * height
        body.append(text(left - 8, y + height / 2 + 4, row, 12, "end"))
        x = left
        for name, w in zip(columns, width_of):
            mean, paper = cells.get((row, name), (None, None))
            fill = "#eeeeee" if mean is None else colour(mean)
            ink = "#ffffff" if mean is not None and mean > 0.55 else "#222222"
            body.append(
                f'<rect x="{x:.1f}" y="{y:.1f}" width="{w}" height="{height}" fill="{fill}" stroke="#ffffff"/>'
            )
            label = "–" if mean is None else f"{100 * mean:.0f}"
            if paper is not None:
                body.append(text(x + w / 2, y + 17, label, 13, "middle", ink, "bold"))
                body.append(text(x + w / 2, y + 32, f"({paper:g})", 10, "middle", ink))
            else:
                body.append(text(x + w / 2, y + height / 2 + 5, label, 13, "middle", ink, "bold"))
            x += w
    grid_right = left + sum(width_of)
    bar_y = top + len(rows) * height + 18
    steps = 10
    for k in range(steps):
        body.append(
            f'<rect x="{left + k * 24}" y="{bar_y}" width="24" height="10" fill="{colour((k + 0.5) / steps)}"/>'
        )
    body.append(text(left, bar_y + 24, "0%", 10))
    body.append(text(left + steps * 24, bar_y + 24, "100%", 10, "end"))
    return document(max(grid_right + 14, left + steps * 24 + 14), bar_y + 36, title, body)


def curves_svg(title: str, panels: list[str], labels: list[str], series: dict) -> str:
    """One panel per name in ``panels``; ``series[panel][label] = [(round, mean, lo, hi,
    paper percent or None)]``. A label with one point (BC) is a dashed level across the panel."""
    cols = min(3, max(1, len(panels)))
    grid_rows = math.ceil(len(panels) / cols) if panels else 1
    pw, ph, margin = 250, 170, (44, 34, 40, 16)  # plot size; left, top, bottom, right
    cell_w, cell_h = pw + margin[0] + margin[3], ph + margin[1] + margin[2]
    shown = [label for label in labels if any(label in s for s in series.values())]
    colours = {label: PALETTE[i % len(PALETTE)] for i, label in enumerate(shown)}
    body = []
    lx, ly = 14.0, 44.0
    for label in shown:  # the legend, in rows as wide as the panels
        item = 40 + 7 * len(label)
        if lx + item > max(cols * cell_w, 400) and lx > 14:
            lx, ly = 14.0, ly + 22
        body.append(
            f'<line x1="{lx:.1f}" y1="{ly}" x2="{lx + 22:.1f}" y2="{ly}" stroke="{colours[label]}" stroke-width="2.5"/>'
        )
        body.append(text(lx + 28, ly + 4, label, 12))
        lx += item
    top = ly + 22
    max_round = (
        max((p[0] for s in series.values() for pts in s.values() for p in pts), default=1) or 1
    )
    for n, panel in enumerate(panels):
        ox = (n % cols) * cell_w + margin[0]
        oy = top + (n // cols) * cell_h + margin[1]
        at = _axes(ox, oy, pw, ph, max_round)

        body.append(text(ox, oy - 10, panel, 12, weight="bold"))
        for v in (0.0, 0.5, 1.0):
            _, y = at(0, v)
            body.append(
                f'<line x1="{ox}" y1="{y:.1f}" x2="{ox + pw}" y2="{y:.1f}" stroke="#dddddd"/>'
            )
            body.append(text(ox - 6, y + 4, f"{100 * v:.0f}%", 10, "end"))
        for k in range(max_round + 1):
            x, y = at(k, 0)
            body.append(text(x, y + 16, str(k), 10, "middle"))
        body.append(text(ox + pw / 2, oy + ph + 30, "round", 10, "middle", "#555555"))
        for label, points in series.get(panel, {}).items():
            c = colours.get(label, "#000000")
            points = sorted(points)
            if len(points) == 1:
                _, mean, _, _, paper = points[0]
                _, y = at(0, mean)
                body.append(
                    f'<line x1="{ox}" y1="{y:.1f}" x2="{ox + pw}" y2="{y:.1f}" stroke="{c}" stroke-width="2" stroke-dasharray="6 4"/>'
                )
            else:
                xy = " ".join(f"{x:.1f},{y:.1f}" for x, y in (at(r, m) for r, m, *_ in points))
                body.append(f'<polyline points="{xy}" fill="none" stroke="{c}" stroke-width="2"/>')
            for r, mean, lo, hi, paper in points:
                x, y = at(r, mean)
                _, ylo = at(r, lo)
                _, yhi = at(r, hi)
                body.append(
                    f'<line x1="{x:.1f}" y1="{ylo:.1f}" x2="{x:.1f}" y2="{yhi:.1f}" stroke="{c}" stroke-width="1"/>'
                )
                body.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3.5" fill="{c}"/>')
                if paper is not None:
                    px, py = at(r, paper / 100)
                    body.append(
                        f'<circle cx="{px:.1f}" cy="{py:.1f}" r="4.5" fill="none" stroke="{c}" stroke-width="1.5"/>'
                    )
    return document(max(cols * cell_w, 400), top + grid_rows * cell_h, title, body)


def _axes(ox: float, oy: float, width: float, height: float, max_round: int):
    """(round, success 0-1) -> the point in a panel whose plot starts at (ox, oy)."""

    def at(round_: float, value: float) -> tuple[float, float]:
        return ox + width * round_ / max_round, oy + height * (1 - value)

    return at
