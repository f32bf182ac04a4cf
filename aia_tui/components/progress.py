"""Where the session is: round and episode, and the phase in progress (demonstrations,
teaching, retraining with its loss, evaluation) with a bar, its count and an ETA.

The engine's statuses and progress messages carry ``done``, ``total`` and ``eta_s`` for every
long phase; the bar and the count come from those, never from a guess here.
"""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Label, ProgressBar

from aia_engine.protocol import EvalProgress, Status, TrainProgress

PHASE_NAMES = {
    "starting": "starting the engine",
    "demos": "recording demonstrations",
    "teaching": "teaching",
    "training": "retraining",
    "evaluating": "evaluating",
}


def eta_text(seconds: float | None) -> str:
    """"ETA 1:05", "ETA 1:02:07"; nothing while the engine cannot tell yet."""
    if seconds is None or seconds != seconds or seconds < 0:
        return ""
    whole = int(round(seconds))
    hours, rest = divmod(whole, 3600)
    minutes, secs = divmod(rest, 60)
    return f"ETA {hours}:{minutes:02d}:{secs:02d}" if hours else f"ETA {minutes}:{secs:02d}"


def count_text(phase: str, done: int, total: int) -> str:
    """The count under the phase's name; with the ETA it fits the side panel (28 columns)."""
    if phase == "demos":
        return f"{done}/{total} done"
    if phase == "training":
        return f"epoch {done}/{total}"
    if phase == "evaluating":
        return f"{done}/{total} episodes"
    return f"{done}/{total}"


def phase_name(phase: str, round_: int) -> str:
    """The phase's name as its progress messages name it; one line of the side panel."""
    if phase == "training" and not round_:
        return "pre-training"
    return PHASE_NAMES.get(phase, phase)


class RoundProgress(Vertical):
    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.rounds = 0
        self.episodes_per_round = 0

    def compose(self) -> ComposeResult:
        yield Label("", id="where")
        yield Label("", id="phase")
        yield Label("", id="count")
        yield ProgressBar(show_eta=False, id="phase-bar")
        yield Label("", id="loss")

    def configure(self, rounds: int, episodes_per_round: int) -> None:
        self.rounds, self.episodes_per_round = rounds, episodes_per_round

    def _label(self, name: str, text: str) -> None:
        """One-line labels: repaint on a change only, and never re-layout."""
        label = self.query_one(f"#{name}", Label)
        if str(label.content) != text:
            label.update(text, layout=False)

    def _bar(self, progress: float, total: float | None) -> None:
        bar = self.query_one(ProgressBar)
        if (bar.progress, bar.total) != (progress, total):
            bar.update(total=total, progress=progress)

    def _phase(self, name: str, done: int, total: int, eta_s: float | None, phase: str) -> None:
        parts = [count_text(phase, done, total)] if total else []
        if eta := eta_text(eta_s):
            parts.append(eta)
        self._label("phase", name)
        self._label("count", " · ".join(parts))
        self._bar(min(done, total) if total else 0, total or None)

    def show_status(self, m: Status) -> None:
        where = f"round {m.round}/{self.rounds}" if m.round else "before round 1"
        if m.phase != "training":
            self._label("loss", "")
        if m.phase == "teaching" and m.episode is not None:
            episode = m.episode + 1
            where += f" · episode {episode}/{self.episodes_per_round}"
            self._label("where", where)
            self._label("phase", "teaching")
            self._label("count", f"step {m.step or 0}")
            self._bar(episode - 1, self.episodes_per_round or None)
        elif m.phase in ("training", "evaluating", "demos"):
            self._label("where", where)
            self._phase(phase_name(m.phase, m.round), m.done, m.total, m.eta_s, m.phase)
        else:
            self._label("where", where)
            self._label("phase", phase_name(m.phase, m.round))
            self._label("count", "")
            self._bar(0, None)

    def show_training(self, m: TrainProgress) -> None:
        verb = "retraining" if m.round else "pre-training"
        self._phase(verb, m.epoch, m.epochs, m.eta_s, "training")
        text = f"loss {m.loss:.4f}"
        if m.val_loss is not None:
            text += f" · val {m.val_loss:.4f}"
        self._label("loss", text)

    def show_evaluation(self, m: EvalProgress) -> None:
        self._phase("evaluating", m.done, m.total, m.eta_s, "evaluating")
