"""The reports' figures, on svg's axes: a session's success, stage success and training loss
(embedded in its HTML page), a sweep's heatmap and success after each round (files of their own).
"""

from __future__ import annotations

import math

from aia_engine.render.html import escape
from aia_engine.render.numbers import interval, percent
from aia_engine.render.svg import (
    OKABE_ITO,
    TABLEAU10,
    Axes,
    colour,
    document,
    embedded,
    linear_ticks,
    log_ticks,
    text,
)

QUARTERS = (0, 0.25, 0.5, 0.75, 1.0)


def _success_grid(axes: Axes) -> list[str]:
    """The session figures' 0-100% gridlines, the zero line darker."""
    return axes.grid(
        QUARTERS,
        percent,
        lambda tick: f'stroke="currentColor" stroke-opacity="{0.6 if tick == 0 else 0.15}"',
    )


# -- a session (embedded) --------------------------------------------------------------------


def svg_success(rounds: list[dict]) -> str:
    """Success per evaluated round: bars with 95% interval whiskers."""
    width, height, left, top, bottom = 520, 240, 48, 18, 40
    axes = Axes(left, top, float(width - left - 12), height - top - bottom, x_max=len(rounds))
    parts = _success_grid(axes)
    bar = min(48.0, axes.width / len(rounds) * 0.6)
    for i, r in enumerate(rounds):
        cx, rate = axes.x(i + 0.5), r["success_rate"]
        lo, hi = r["interval95"]
        tip = f"round {r['round']}: {percent(rate)} (95% interval {interval(r['interval95'])}, {r['eval_episodes']} episodes)"
        parts.append(
            f'<rect x="{cx - bar / 2:.1f}" y="{axes.y(rate):.1f}" width="{bar:.1f}" '
            f'height="{axes.height * rate:.1f}" fill="{OKABE_ITO[0]}"><title>{escape(tip)}</title></rect>'
        )
        if lo is not None:
            y_lo, y_hi = axes.y(lo), axes.y(hi)
            parts.append(
                f'<path d="M{cx:.1f} {y_lo:.1f}V{y_hi:.1f}M{cx - 6:.1f} {y_lo:.1f}h12M{cx - 6:.1f} '
                f'{y_hi:.1f}h12" stroke="currentColor" stroke-width="1.5" fill="none"/>'
            )
        parts.append(
            f'<text x="{cx + bar / 2 + 3:.1f}" y="{axes.y(rate) + 12:.1f}">{escape(percent(rate))}</text>'
        )
        parts.append(
            f'<text x="{cx:.1f}" y="{axes.bottom + 16}" text-anchor="middle">{r["round"]}</text>'
        )
    parts.append(
        f'<text x="{axes.left + axes.width / 2:.1f}" y="{height - 6}" text-anchor="middle">round</text>'
    )
    return embedded(width, height, "Success per round with 95% intervals", parts)


def svg_stages(rounds: list[dict], stage_names: list[str]) -> str:
    """Cumulative stage success per evaluated round: one group of bars per round."""
    legend_h = 18 * len(stage_names)
    width, left, top, plot_h = 520, 48, 18, 180
    height = top + plot_h + 40 + legend_h
    axes = Axes(left, top, float(width - left - 12), plot_h, x_max=len(rounds))
    parts = _success_grid(axes)
    bar = min(28.0, axes.width / len(rounds) * 0.8 / max(1, len(stage_names)))
    for i, r in enumerate(rounds):
        start = axes.x(i + 0.5) - bar * len(stage_names) / 2
        for j, (name, rate) in enumerate(zip(stage_names, r["stage_rates"])):
            tip = f"round {r['round']}, {name}: {percent(rate)}"
            parts.append(
                f'<rect x="{start + j * bar:.1f}" y="{axes.y(rate):.1f}" width="{bar - 1:.1f}" '
                f'height="{axes.height * rate:.1f}" fill="{OKABE_ITO[j % len(OKABE_ITO)]}"><title>{escape(tip)}</title></rect>'
            )
        parts.append(
            f'<text x="{axes.x(i + 0.5):.1f}" y="{axes.bottom + 16}" text-anchor="middle">'
            f"{r['round']}</text>"
        )
    y = axes.bottom + 36
    for j, name in enumerate(stage_names):
        parts.append(
            f'<rect x="{left}" y="{y + 18 * j - 10}" width="12" height="12" fill="{OKABE_ITO[j % len(OKABE_ITO)]}"/>'
            f'<text x="{left + 18}" y="{y + 18 * j}">{escape(name)}</text>'
        )
    return embedded(width, height, "Cumulative stage success per round", parts)


def svg_loss(history: list[dict]) -> str:
    """Training loss per epoch, the rounds one after another; ``history`` as loss_history
    returns it (at least one round with a loss). The loss axis is logarithmic when the losses
    span more than a factor of ten (pre-training usually falls that far), linear from zero
    otherwise."""
    width, height, left, right, top, bottom = 520, 250, 56, 12, 24, 40
    losses = [v for h in history for v in h["train_loss"] if v is not None]
    log = min(losses) > 0 and max(losses) / min(losses) > 10
    ticks = log_ticks(losses) if log else linear_ticks(max(losses))
    epochs = sum(len(h["train_loss"]) for h in history)
    axes = Axes(
        left, top, width - left - right, height - top - bottom,
        x_max=max(1, epochs - 1), y_low=ticks[0], y_high=ticks[-1], log=log,
    )
    parts = axes.grid(ticks, lambda tick: f"{tick:g}", lambda tick: 'stroke="currentColor" stroke-opacity="0.15"')
    start = 0
    for i, h in enumerate(history):
        line_colour = OKABE_ITO[i % len(OKABE_ITO)]
        x0 = axes.x(start)
        if start:
            parts.append(
                f'<line x1="{x0:.1f}" y1="{axes.top}" x2="{x0:.1f}" y2="{axes.bottom}" '
                'stroke="currentColor" stroke-opacity="0.4" stroke-dasharray="3 3"/>'
            )
        parts.append(f'<text x="{x0 + 3:.1f}" y="{axes.top - 8}">{h["round"]}</text>')
        for run in runs(h["train_loss"]):
            points = " ".join(f"{axes.x(start + e):.1f},{axes.y(v):.1f}" for e, v in run)
            last = h["train_loss"][-1]
            tip = (
                f"round {h['round']}: {len(h['train_loss'])} epochs, last loss "
                + ("–" if last is None else f"{last:.4f}")
            )
            if len(run) == 1:
                (e, v), = run
                parts.append(
                    f'<circle cx="{axes.x(start + e):.1f}" cy="{axes.y(v):.1f}" r="2.5" '
                    f'fill="{line_colour}"><title>{tip}</title></circle>'
                )
            else:
                parts.append(
                    f'<polyline points="{points}" fill="none" stroke="{line_colour}" stroke-width="1.8">'
                    f"<title>{tip}</title></polyline>"
                )
        start += len(h["train_loss"])
    parts.append(
        f'<line x1="{axes.left}" y1="{axes.bottom}" x2="{axes.right}" y2="{axes.bottom}" '
        'stroke="currentColor" stroke-opacity="0.6"/>'
        f'<text x="{axes.left + axes.width / 2:.1f}" y="{height - 8}" text-anchor="middle">'
        f"epoch (rounds marked above; {'log' if log else 'linear'} loss axis)</text>"
    )
    return embedded(width, height, "Training loss per epoch, round after round", parts)


def runs(values: list[float | None]) -> list[list[tuple[int, float]]]:
    """Consecutive values as (index, value) runs: a missing one (a diverged epoch) breaks the line."""
    found, current = [], []
    for index, value in enumerate(values):
        if value is None:
            if current:
                found.append(current)
            current = []
        else:
            current.append((index, value))
    return [*found, current] if current else found


# -- a sweep (files) -------------------------------------------------------------------------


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
    colours = {label: TABLEAU10[i % len(TABLEAU10)] for i, label in enumerate(shown)}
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
        axes = Axes((n % cols) * cell_w + margin[0], top + (n // cols) * cell_h + margin[1], pw, ph, x_max=max_round)
        body.append(text(axes.left, axes.top - 10, panel, 12, weight="bold"))
        body += axes.grid(
            (0.0, 0.5, 1.0),
            percent,
            lambda tick: 'stroke="#dddddd"',
            lambda x, y, label: text(x, y, label, 10, "end"),
        )
        for k in range(max_round + 1):
            body.append(text(axes.x(k), axes.bottom + 16, str(k), 10, "middle"))
        body.append(text(axes.left + pw / 2, axes.bottom + 30, "round", 10, "middle", "#555555"))
        for label, points in series.get(panel, {}).items():
            c = colours.get(label, "#000000")
            points = sorted(points)
            if len(points) == 1:
                _, mean, _, _, paper = points[0]
                y = axes.y(mean)
                body.append(
                    f'<line x1="{axes.left}" y1="{y:.1f}" x2="{axes.right}" y2="{y:.1f}" stroke="{c}" stroke-width="2" stroke-dasharray="6 4"/>'
                )
            else:
                xy = " ".join(f"{axes.x(r):.1f},{axes.y(m):.1f}" for r, m, *_ in points)
                body.append(f'<polyline points="{xy}" fill="none" stroke="{c}" stroke-width="2"/>')
            for r, mean, lo, hi, paper in points:
                x, y = axes.x(r), axes.y(mean)
                body.append(
                    f'<line x1="{x:.1f}" y1="{axes.y(lo):.1f}" x2="{x:.1f}" y2="{axes.y(hi):.1f}" stroke="{c}" stroke-width="1"/>'
                )
                body.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3.5" fill="{c}"/>')
                if paper is not None:
                    body.append(
                        f'<circle cx="{x:.1f}" cy="{axes.y(paper / 100):.1f}" r="4.5" fill="none" stroke="{c}" stroke-width="1.5"/>'
                    )
    return document(max(cols * cell_w, 400), top + grid_rows * cell_h, title, body)
