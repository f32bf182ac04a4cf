"""SVG written by hand: a plot's axes and gridlines, labels, colours, and the two kinds of file.

Plain SVG 1.1 (rectangles, lines, polylines, circles, text; no scripts, fonts or external
references). Text is escaped as in HTML (aia_engine.render.html.escape): SVG is XML, with the
same special characters. A figure is either embedded in the session's HTML page, where the
page's style sheet sets fonts and follows a light or dark theme (``embedded``), or a file of its
own, on white so that it reads in GitHub's light and dark themes (``document``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise

from aia_engine.render.html import escape

FONT = "Helvetica, Arial, sans-serif"
# Okabe-Ito, distinguishable with every common colour-vision deficiency: the session export.
OKABE_ITO = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#7f7f7f")
# Tableau 10: the sweep figures, up to ten methods side by side.
TABLEAU10 = (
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
# A sequential scale (light yellow to dark blue), as colour stops from 0 to 1.
SCALE = (
    (0.0, (255, 255, 217)),
    (0.25, (199, 233, 180)),
    (0.5, (65, 182, 196)),
    (0.75, (34, 94, 168)),
    (1.0, (8, 29, 88)),
)


def colour(value: float) -> str:
    """The scale's colour at ``value`` in [0, 1]."""
    value = min(1.0, max(0.0, value))
    for (x0, c0), (x1, c1) in pairwise(SCALE):
        if value <= x1:
            t = (value - x0) / (x1 - x0)
            return "#" + "".join(f"{round(a + (b - a) * t):02x}" for a, b in zip(c0, c1))
    return "#" + "".join(f"{c:02x}" for c in SCALE[-1][1])


def coord(value: float) -> str:
    """A coordinate: a whole number given as an int as it is, any other to one decimal."""
    return str(value) if isinstance(value, int) else f"{value:.1f}"


@dataclass(frozen=True)
class Axes:
    """Where a plot's values land: its top left corner at (left, top); x from 0 to ``x_max``
    across ``width``; y from ``y_low`` to ``y_high`` up ``height``, on a log10 scale if ``log``."""

    left: float
    top: float
    width: float
    height: float
    x_max: float = 1
    y_low: float = 0.0
    y_high: float = 1.0
    log: bool = False

    @property
    def right(self) -> float:
        return self.left + self.width

    @property
    def bottom(self) -> float:
        return self.top + self.height

    def x(self, value: float) -> float:
        return self.left + self.width / self.x_max * value

    def y(self, value: float) -> float:
        scale = math.log10 if self.log else float
        low, high = scale(self.y_low), scale(self.y_high)
        return float(self.top + self.height * (1 - (scale(value) - low) / (high - low)))

    def grid(
        self,
        ticks,
        label: Callable[[float], str],
        stroke: Callable[[float], str],
        draw_label: Callable[[float, float, str], str] | None = None,
    ) -> list[str]:
        """A horizontal line across the plot at each tick, its label left of the axis.

        ``stroke``: the line's paint attributes for a tick; ``draw_label(x, y, text)``: the
        label's element (default: plain text, right-aligned, styled by the page)."""
        draw_label = draw_label or page_label
        parts = []
        for tick in ticks:
            y = self.y(tick)
            parts.append(
                f'<line x1="{coord(self.left)}" y1="{y:.1f}" x2="{coord(self.right)}" y2="{y:.1f}" '
                f"{stroke(tick)}/>"
            )
            parts.append(draw_label(self.left - 6, y + 4, label(tick)))
        return parts


def page_label(x: float, y: float, content: str) -> str:
    """A y-axis label for a figure embedded in a page (its font from the page's style)."""
    return f'<text x="{coord(x)}" y="{coord(y)}" text-anchor="end">{escape(content)}</text>'


def embedded(width: int, height: int, label: str, parts: list[str]) -> str:
    """A figure for an HTML page: sized, named for screen readers, coloured by the page."""
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {height}" width="{width}" '
        f'height="{height}" role="img" aria-label="{escape(label)}"><title>{escape(label)}</title>'
        + "".join(parts)
        + "</svg>"
    )


def text(
    x: float,
    y: float,
    content: str,
    size: int = 12,
    anchor: str = "start",
    fill: str = "#222",
    weight: str = "normal",
) -> str:
    """Text in a figure file, which has no style sheet: its size and colour stated."""
    return (
        f'<text x="{x:.1f}" y="{y:.1f}" font-size="{size}" text-anchor="{anchor}" fill="{fill}" '
        f'font-weight="{weight}">{escape(content)}</text>'
    )


def title_width(title: str) -> float:
    return 24 + 8.6 * len(title)  # bold 14 px


def document(width: float, height: float, title: str, body: list[str]) -> str:
    """A figure file: white background, its title written at the top, at least as wide as it."""
    width = max(width, title_width(title))
    return (
        "\n".join(
            [
                (
                    f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
                    f'viewBox="0 0 {width:.0f} {height:.0f}" font-family="{escape(FONT)}">'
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


def linear_ticks(top: float) -> list[float]:
    """0 up to the smallest 1-2-5 step times four at or above ``top``."""
    if top <= 0:
        return [0.0, 1.0]
    magnitude = 10 ** math.floor(math.log10(top / 4))
    step = next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude * 4 >= top)
    return [round(step * i, 12) for i in range(5)]


def log_ticks(values: list[float]) -> list[float]:
    """The 1-2-5 values from the largest at or below the lowest value to the smallest at or
    above the highest (only the powers of ten between the ends when that makes too many)."""
    low, high = min(values), max(values)
    candidates = [
        m * 10.0**k
        for k in range(math.floor(math.log10(low)) - 1, math.ceil(math.log10(high)) + 1)
        for m in (1, 2, 5)
    ]
    start = max(v for v in candidates if v <= low * (1 + 1e-9))
    end = min(v for v in candidates if v >= high * (1 - 1e-9))
    ticks = [float(f"{v:.12g}") for v in candidates if start <= v <= end]
    if len(ticks) > 7:  # more than about two decades: label the powers of ten and the ends
        ends = (ticks[0], ticks[-1])
        ticks = [v for v in ticks if v in ends or round(math.log10(v), 9).is_integer()]
    return ticks
