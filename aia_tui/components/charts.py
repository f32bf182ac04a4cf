"""Rates over rounds as text: bars and sparklines that work in any terminal."""

from __future__ import annotations

from rich.table import Table
from rich.text import Text

from aia_tui.components.scoreboard import percent
from aia_tui.safe_text import one_line
from aia_tui.sessions import RoundSummary

_SPARKS = "▁▂▃▄▅▆▇█"


def spark(values: list[float | None]) -> str:
    """One character per value in 0..1 (a gap for a missing one)."""
    return "".join(" " if v is None else _SPARKS[min(len(_SPARKS) - 1, int(v * len(_SPARKS)))] for v in values)


def bar(value: float | None, width: int) -> str:
    if value is None:
        return ""
    filled = value * width
    full = int(filled)
    partial = " ▏▎▍▌▋▊▉"[int((filled - full) * 8)] if full < width else ""
    return ("█" * full + partial).ljust(width)


def rounds_table(rounds: tuple[RoundSummary, ...], bar_style: str, bar_width: int = 20) -> Table:
    """Success per round as bars, with its interval, alpha and loss."""
    table = Table(box=None, padding=(0, 1), header_style="bold", expand=False)
    for name, justify in (("round", "right"), ("success", "left"), ("", "right"), ("95% interval", "left"),
                          ("α", "right"), ("loss", "right")):
        table.add_column(name, justify=justify, no_wrap=True)
    for r in rounds:
        low, high = r.interval95
        table.add_row(
            "pre" if r.round == 0 else str(r.round), Text(bar(r.success_rate, bar_width), bar_style),
            percent(r.success_rate), f"{percent(low)}–{percent(high)}",
            "–" if r.alpha is None else f"{r.alpha:.2f}",
            "–" if r.train_loss is None else f"{r.train_loss:.4f}",
        )
    return table


def stages_table(rounds: tuple[RoundSummary, ...], stage_names: tuple[str, ...], spark_style: str) -> Table:
    """Each stage's cumulative success over rounds: a sparkline, then first and last value."""
    table = Table(box=None, padding=(0, 1), header_style="bold", expand=False)
    table.add_column("stage", no_wrap=True, max_width=28, overflow="ellipsis")
    table.add_column("over rounds", no_wrap=True)
    table.add_column("first", justify="right")
    table.add_column("last", justify="right")
    for i, name in enumerate(stage_names):
        values = [r.stage_rates[i] if i < len(r.stage_rates) else None for r in rounds]
        table.add_row(Text(one_line(name)), Text(spark(values), spark_style),
                      percent(values[0] if values else None), percent(values[-1] if values else None))
    success = [r.success_rate for r in rounds]
    table.add_row(Text("success", "bold"), Text(spark(success), f"bold {spark_style}"),
                  percent(success[0] if success else None), percent(success[-1] if success else None))
    return table
