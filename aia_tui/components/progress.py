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

    def configure(self, rounds: int, episodes_per_round: int) -> None:
        self.rounds, self.episodes_per_round = rounds, episodes_per_round

    def _set(self, where: str, phase: str, progress: float | None, total: float | None) -> None:
        self.query_one("#where", Label).update(where)
        self.query_one("#phase", Label).update(phase)
        self.query_one(ProgressBar).update(total=total, progress=progress or 0)

    def show_status(self, status: dict) -> None:
        phase, round_ = status.get("phase", ""), status.get("round", 0)
        where = f"round {round_}/{self.rounds}" if round_ else "pre-training"
        if phase == "teaching" and "episode" in status:
            episode = int(status["episode"]) + 1
            where += f" · episode {episode}/{self.episodes_per_round}"
            self._set(where, f"teaching · step {status.get('step', 0)}", episode - 1, self.episodes_per_round or None)
        elif phase in ("training", "evaluating", "demos"):
            bar = self.query_one(ProgressBar)
            self._set(where, PHASE_NAMES[phase], bar.progress if bar.total == status.get("total") else 0,
                      status.get("total") or None)
        else:
            self._set(where, PHASE_NAMES.get(phase, phase), 0, None)

    def show_training(self, message: dict) -> None:
        loss = message.get("loss")
        text = f"retraining · epoch {message.get('epoch', 0)}/{message.get('epochs', '?')}"
        if isinstance(loss, (int, float)):
            text += f" · loss {loss:.4f}"
        self.query_one("#phase", Label).update(text)
        self.query_one(ProgressBar).update(total=message.get("epochs") or None, progress=message.get("epoch", 0))

    def show_evaluation(self, message: dict) -> None:
        done, total = message.get("done", 0), message.get("total")
        self.query_one("#phase", Label).update(f"evaluating · {done}/{total or '?'} episodes")
        self.query_one(ProgressBar).update(total=total or None, progress=done)
