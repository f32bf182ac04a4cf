"""Where the session is: round and episode, and the phase in progress (demonstrations,
teaching, retraining with its loss, evaluation) with a progress bar."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Label, ProgressBar

PHASE_NAMES = {
    "starting": "starting the engine",
    "demos": "recording demonstrations",
    "teaching": "teaching",
    "training": "retraining",
    "evaluating": "evaluating",
}


class RoundProgress(Vertical):
    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.rounds = 0
        self.episodes_per_round = 0

    def compose(self) -> ComposeResult:
        yield Label("", id="where")
        yield Label("", id="phase")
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

    def _set(self, where: str, phase: str, progress: float | None, total: float | None) -> None:
        self._label("where", where)
        self._label("phase", phase)
        if "training" not in phase:
            self._label("loss", "")
        self._bar(progress or 0, total)

    def show_status(self, status: dict) -> None:
        phase, round_ = status.get("phase", ""), status.get("round", 0)
        where = f"round {round_}/{self.rounds}" if round_ else "pre-training"
        if phase == "teaching" and "episode" in status:
            episode = int(status["episode"]) + 1
            where += f" · episode {episode}/{self.episodes_per_round}"
            self._set(where, f"teaching · step {status.get('step', 0)}", episode - 1, self.episodes_per_round or None)
        elif phase in ("training", "evaluating", "demos"):
            bar = self.query_one(ProgressBar)
            name = "training on the demos" if phase == "training" and not round_ else PHASE_NAMES[phase]
            self._set(where, name, bar.progress if bar.total == status.get("total") else 0,
                      status.get("total") or None)
        else:
            self._set(where, PHASE_NAMES.get(phase, phase), 0, None)

    def show_training(self, message: dict) -> None:
        loss, val = message.get("loss"), message.get("val_loss")
        verb = "retraining" if message.get("round") else "training"
        self._label("phase", f"{verb} · epoch {message.get('epoch', 0)}/{message.get('epochs', '?')}")
        text = f"loss {loss:.4f}" if isinstance(loss, (int, float)) else ""
        if isinstance(val, (int, float)):
            text += f" · val {val:.4f}"
        self._label("loss", text)
        self._bar(message.get("epoch", 0), message.get("epochs") or None)

    def show_evaluation(self, message: dict) -> None:
        done, total = message.get("done", 0), message.get("total")
        self._label("phase", f"evaluating · {done}/{total or '?'} episodes")
        self._bar(done, total or None)
