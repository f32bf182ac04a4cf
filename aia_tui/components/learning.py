"""What the policy learned, as charts: success per round with its 95% interval, the stages
reached per round, and the training loss per epoch, round after round.

Drawn with plotext through textual-plotext (Textual's own wrapper of it), in the app's theme.
Under each chart a line of its figures, exact as the session records them (a chart's axes
round). ``LossChart`` takes a session's whole history (``show``) or a live run epoch by epoch
(``add_epoch`` / ``add_train_progress``, the engine's ``train_progress`` messages), so that the
teach screen can show it while a round retrains.
"""

from __future__ import annotations

import math

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Static
from textual_plotext import PlotextPlot

from aia_engine import limits
from aia_engine.render.svg import log_ticks
from aia_tui.components.scoreboard import percent
from aia_tui.safe_text import one_line
from aia_tui.sessions import LossCurve, RoundSummary

PERCENT_TICKS = (0, 25, 50, 75, 100)
LEGEND_NAME = 24  # characters of a stage name in a chart's legend


def round_label(round_: int) -> str:
    return "pre" if round_ == 0 else f"r{round_}"


def success_figures(rounds: tuple[RoundSummary, ...]) -> str:
    """``pre 0% (95% 0–30%) · r1 25% (95% 0–55%)``."""
    return " · ".join(f"{round_label(r.round)} {percent(r.success_rate)} (95% {percent(r.interval95[0])}–"
                      f"{percent(r.interval95[1])})" for r in rounds) or "no evaluated rounds yet"


def stage_figures(rounds: tuple[RoundSummary, ...], stage_names: tuple[str, ...]) -> list[str]:
    """One line per stage: its cumulative success in each round (``lift: pre 0% · r1 25%``)."""
    return [f"{one_line(name)}: " + " · ".join(
        f"{round_label(r.round)} {percent(r.stage_rates[i] if i < len(r.stage_rates) else None)}" for r in rounds)
        for i, name in enumerate(stage_names)]


def loss_figures(curves: tuple[LossCurve, ...]) -> str:
    """``pre: 5 epochs, 0.9000 → 0.2000 · r1: 1 epoch, 0.5000``."""
    parts = []
    for c in curves:
        first = next((v for v in c.train_loss if v is not None), None)
        epochs = f"{len(c.train_loss)} epoch{'s' if len(c.train_loss) != 1 else ''}"
        values = "–" if c.last is None else (f"{c.last:.4f}" if len(c.train_loss) == 1 else
                                            f"{first:.4f} → {c.last:.4f}")
        parts.append(f"{round_label(c.round)}: {epochs}, {values}")
    return " · ".join(parts) or "no training loss recorded yet"


def epoch_axis(curves: tuple[LossCurve, ...]) -> list[tuple[LossCurve, list[int]]]:
    """Each curve with its epochs on one axis, the rounds one after another (from 1)."""
    out, start = [], 0
    for c in curves:
        out.append((c, [start + e + 1 for e in range(len(c.train_loss))]))
        start += len(c.train_loss)
    return out


def log_scale(curves: tuple[LossCurve, ...]) -> bool:
    """A logarithmic loss axis where the losses span more than a factor of ten (pre-training's
    usually do), as the HTML export draws it."""
    losses = [v for c in curves for v in c.train_loss if v is not None]
    return bool(losses) and min(losses) > 0 and max(losses) / min(losses) > 10


def epoch_ticks(last: int) -> list[int]:
    """Whole epochs from 1 to ``last`` at the finest 1-2-5 step that makes at most six, ``last``
    among them (where the curve ends; a step tick closer to it than half a step gives way): an
    epoch axis labelled 14.5 and 41.5 reads as a bug."""
    for step in (m * 10**k for k in range(len(str(max(1, last)))) for m in (1, 2, 5)):
        ticks = [1, *range(step, last, step)]
        if len(ticks) > 1 and last - ticks[-1] < step / 2:
            ticks.pop()
        ticks = list(dict.fromkeys([*ticks, last]))
        if len(ticks) <= 6:
            return ticks
    return [1, last]


class LearningChart(Vertical):
    """A plot and the line of its figures; what it was given is drawn once it is mounted."""

    DEFAULT_CSS = """
    LearningChart { height: 1fr; min-height: 14; }
    LearningChart > .chart-plot { height: 1fr; min-height: 6; }
    LearningChart > .chart-figures { height: auto; max-height: 8; padding: 0 1; color: $text-muted; }
    """
    TITLE = ""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.shown: tuple = ()

    def on_mount(self) -> None:
        self.show(*self.shown)

    def show(self, *data) -> None:
        self.shown = data
        if self.is_mounted:
            self.draw(*data)

    def draw(self, *data) -> None:
        raise NotImplementedError

    def compose(self) -> ComposeResult:
        yield PlotextPlot(classes="chart-plot")
        yield Static("", classes="chart-figures")

    @property
    def plot(self):
        return self.query_one(PlotextPlot)

    def _draw(self, figures: str) -> None:
        self.query_one(".chart-figures", Static).update(Text(figures))  # names from files: no markup
        self.plot.refresh()

    def _fresh(self):
        plt = self.plot.plt
        plt.clear_data()
        plt.clear_figure()
        plt.title(self.TITLE)
        return plt


class SuccessChart(LearningChart):
    """Success per round as bars, each with its 95% interval (Wilson) as a whisker."""

    TITLE = "Success per round (bars) with its 95% interval"

    def show(self, rounds: tuple[RoundSummary, ...] = ()) -> None:
        super().show(tuple(rounds))

    def draw(self, rounds: tuple[RoundSummary, ...]) -> None:
        plt = self._fresh()
        if rounds:
            x = list(range(1, len(rounds) + 1))
            plt.bar(x, [100 * r.success_rate for r in rounds], width=0.4, color="green")
            for xi, r in zip(x, rounds):
                low, high = (100 * v for v in r.interval95)
                plt.plot([xi, xi], [low, high], marker="│", color="red")
                plt.scatter([xi, xi], [low, high], marker="─", color="red")
            plt.xticks(x, [round_label(r.round) for r in rounds])
        plt.ylim(0, 100)
        plt.yticks(list(PERCENT_TICKS), [f"{t}%" for t in PERCENT_TICKS])
        self._draw(success_figures(rounds))


class StageChart(LearningChart):
    """Each round's cumulative success of every stage, as grouped bars."""

    TITLE = "Stages reached per round (cumulative)"

    def show(self, rounds: tuple[RoundSummary, ...] = (), stage_names: tuple[str, ...] = ()) -> None:
        super().show(tuple(rounds), tuple(stage_names))

    def draw(self, rounds: tuple[RoundSummary, ...], stage_names: tuple[str, ...]) -> None:
        plt = self._fresh()
        if rounds and stage_names:
            series = [[100 * (r.stage_rates[i] if i < len(r.stage_rates) else 0.0) for r in rounds]
                      for i in range(len(stage_names))]
            names = [_legend(name) for name in stage_names]
            plt.multiple_bar([round_label(r.round) for r in rounds], series, labels=names)
        plt.ylim(0, 100)
        plt.yticks(list(PERCENT_TICKS), [f"{t}%" for t in PERCENT_TICKS])
        self._draw("\n".join(stage_figures(rounds, stage_names)))


class LossChart(LearningChart):
    """Training loss per epoch, the rounds one after another (a line each)."""

    TITLE = "Training loss per epoch, round after round"

    @property
    def curves(self) -> tuple[LossCurve, ...]:
        return self.shown[0] if self.shown else ()

    def show(self, curves: tuple[LossCurve, ...] = ()) -> None:
        super().show(tuple(curves))

    def draw(self, curves: tuple[LossCurve, ...]) -> None:
        plt = self._fresh()
        # plotext applies its own log scale to the stored data at every build, so a chart drawn
        # twice would take the log of a log: the log axis is drawn here as log10 values instead.
        log = log_scale(curves)
        for curve, epochs in epoch_axis(curves):
            points = [(e, math.log10(v) if log else v) for e, v in zip(epochs, curve.train_loss) if v is not None]
            if points:
                plt.plot([e for e, _ in points], [v for _, v in points], label=round_label(curve.round),
                         marker="braille")
        if log:
            ticks = log_ticks([v for c in curves for v in c.train_loss if v is not None])
            plt.yticks([math.log10(t) for t in ticks], [f"{t:g}" for t in ticks])
        epochs = sum(len(c.train_loss) for c in curves)
        if epochs:
            plt.xticks(epoch_ticks(epochs))
        plt.xlabel(f"epoch ({'log' if log else 'linear'} loss axis)")
        self._draw(loss_figures(curves))

    def add_epoch(self, round_: int, epoch: int, loss: float | None) -> None:
        """Epoch ``epoch`` (from 1) of round ``round_`` ended with ``loss``: the epochs a round
        had before it are kept, those from it on (a restarted run) replaced."""
        value = float(loss) if isinstance(loss, (int, float)) and math.isfinite(loss) else None
        curves = [c for c in self.curves if c.round != round_]
        current = next((c.train_loss for c in self.curves if c.round == round_), ())
        losses = (*current[: max(0, epoch - 1)], *([None] * max(0, epoch - 1 - len(current))), value)
        curves.append(LossCurve(round_, losses))
        self.show(tuple(sorted(curves, key=lambda c: c.round)))

    def add_train_progress(self, message: dict) -> None:
        """The engine's ``train_progress`` message (round, epoch, loss; aia_engine/server.py)."""
        round_, epoch = message.get("round"), message.get("epoch")
        if _whole(round_) and _whole(epoch) and 0 <= round_ <= limits.MAX_ROUNDS and 1 <= epoch <= limits.MAX_EPOCHS:
            self.add_epoch(round_, epoch, message.get("loss"))


def _whole(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _legend(name: str) -> str:
    name = one_line(name)
    return name if len(name) <= LEGEND_NAME else name[: LEGEND_NAME - 1] + "…"
