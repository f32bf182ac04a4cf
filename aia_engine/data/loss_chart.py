"""The HTML export's loss curve: training loss per epoch, the rounds one after another, as SVG.

Every label is a number or fixed text (no session text), so nothing here needs escaping. The
loss axis is logarithmic when the losses span more than a factor of ten (pre-training usually
falls that far), linear from zero otherwise.
"""

from __future__ import annotations

import math

WIDTH, HEIGHT, LEFT, RIGHT, TOP, BOTTOM = 520, 250, 56, 12, 24, 40
TITLE = "Training loss per epoch, round after round"


def svg_loss(history: list[dict], colours: tuple[str, ...]) -> str:
    """``history`` as loss_history returns it (at least one round with a loss)."""
    plot_w, plot_h = WIDTH - LEFT - RIGHT, HEIGHT - TOP - BOTTOM
    losses = [v for h in history for v in h["train_loss"] if v is not None]
    log = min(losses) > 0 and max(losses) / min(losses) > 10
    ticks = _log_ticks(losses) if log else _linear_ticks(max(losses))
    low, high = (math.log10(ticks[0]), math.log10(ticks[-1])) if log else (0.0, ticks[-1])

    def y(value: float) -> float:
        v = math.log10(value) if log else value
        return TOP + plot_h * (1 - (v - low) / (high - low))

    epochs = sum(len(h["train_loss"]) for h in history)
    step = plot_w / max(1, epochs - 1)
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {HEIGHT}" width="{WIDTH}" '
        f'height="{HEIGHT}" role="img" aria-label="{TITLE}"><title>{TITLE}</title>'
    ]
    for tick in ticks:
        parts.append(
            f'<line x1="{LEFT}" y1="{y(tick):.1f}" x2="{LEFT + plot_w}" y2="{y(tick):.1f}" '
            'stroke="currentColor" stroke-opacity="0.15"/>'
            f'<text x="{LEFT - 6}" y="{y(tick) + 4:.1f}" text-anchor="end">{tick:g}</text>'
        )
    start = 0
    for i, h in enumerate(history):
        colour = colours[i % len(colours)]
        x0 = LEFT + step * start
        if start:
            parts.append(
                f'<line x1="{x0:.1f}" y1="{TOP}" x2="{x0:.1f}" y2="{TOP + plot_h}" '
                'stroke="currentColor" stroke-opacity="0.4" stroke-dasharray="3 3"/>'
            )
        parts.append(f'<text x="{x0 + 3:.1f}" y="{TOP - 8}">{h["round"]}</text>')
        for run in _runs(h["train_loss"]):
            points = " ".join(f"{LEFT + step * (start + e):.1f},{y(v):.1f}" for e, v in run)
            last = h["train_loss"][-1]
            tip = (
                f"round {h['round']}: {len(h['train_loss'])} epochs, last loss "
                + ("–" if last is None else f"{last:.4f}")
            )
            if len(run) == 1:
                (e, v), = run
                parts.append(
                    f'<circle cx="{LEFT + step * (start + e):.1f}" cy="{y(v):.1f}" r="2.5" '
                    f'fill="{colour}"><title>{tip}</title></circle>'
                )
            else:
                parts.append(
                    f'<polyline points="{points}" fill="none" stroke="{colour}" stroke-width="1.8">'
                    f"<title>{tip}</title></polyline>"
                )
        start += len(h["train_loss"])
    parts.append(
        f'<line x1="{LEFT}" y1="{TOP + plot_h}" x2="{LEFT + plot_w}" y2="{TOP + plot_h}" '
        'stroke="currentColor" stroke-opacity="0.6"/>'
        f'<text x="{LEFT + plot_w / 2:.1f}" y="{HEIGHT - 8}" text-anchor="middle">'
        f"epoch (rounds marked above; {'log' if log else 'linear'} loss axis)</text></svg>"
    )
    return "".join(parts)


def _runs(values: list[float | None]) -> list[list[tuple[int, float]]]:
    """Consecutive finite losses as (epoch, loss) runs: a diverged epoch breaks the line."""
    runs, current = [], []
    for epoch, value in enumerate(values):
        if value is None:
            if current:
                runs.append(current)
            current = []
        else:
            current.append((epoch, value))
    return [*runs, current] if current else runs


def _linear_ticks(top: float) -> list[float]:
    """0 up to the smallest 1-2-5 step times four at or above ``top``."""
    if top <= 0:
        return [0.0, 1.0]
    magnitude = 10 ** math.floor(math.log10(top / 4))
    step = next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude * 4 >= top)
    return [round(step * i, 12) for i in range(5)]


def _log_ticks(losses: list[float]) -> list[float]:
    """The 1-2-5 values from the largest at or below the lowest loss to the smallest at or above
    the highest (only the powers of ten between the ends when that makes too many)."""
    low, high = min(losses), max(losses)
    values = [
        m * 10.0**k
        for k in range(math.floor(math.log10(low)) - 1, math.ceil(math.log10(high)) + 1)
        for m in (1, 2, 5)
    ]
    start = max(v for v in values if v <= low * (1 + 1e-9))
    end = min(v for v in values if v >= high * (1 - 1e-9))
    ticks = [float(f"{v:.12g}") for v in values if start <= v <= end]
    if len(ticks) > 7:  # more than about two decades: label the powers of ten and the ends
        ends = (ticks[0], ticks[-1])
        ticks = [v for v in ticks if v in ends or round(math.log10(v), 9).is_integer()]
    return ticks
