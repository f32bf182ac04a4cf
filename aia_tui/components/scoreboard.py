"""The sub-stage scoreboard: stages reached in this episode, and per round the cumulative stage
success of the evaluation (the paper's Table II), newest rounds kept when space runs out."""

from __future__ import annotations

from rich.table import Table
from rich.text import Text
from textual.widget import Widget

from aia_tui.safe_text import one_line

_ROUND_COLUMN = 6  # "R12 " plus padding


def percent(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f}%"


class StageScoreboard(Widget):
    COMPONENT_CLASSES = {"scoreboard--reached", "scoreboard--pending"}

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.stage_names: tuple[str, ...] = ()
        self.episode: list[bool] | None = None
        self.rounds: dict[int, tuple[float | None, tuple[float, ...]]] = {}

    def set_stage_names(self, names) -> None:
        self.stage_names = tuple(one_line(n) for n in names)
        self.refresh(layout=True)

    def set_episode(self, stages: list[bool] | None) -> None:
        if stages != self.episode:
            self.episode = None if stages is None else list(stages)
            self.refresh()

    def set_round(self, round_: int, success_rate: float | None, stage_rates) -> None:
        self.rounds[int(round_)] = (success_rate, tuple(float(r) for r in stage_rates))
        self.refresh()

    def get_content_height(self, container, viewport, width: int) -> int:
        return len(self.stage_names) + 2  # header, stages, success

    def render(self) -> Table:
        name_width = min(max((len(n) for n in self.stage_names), default=5), 26)
        room = max(0, self.content_size.width - name_width - 8)
        shown = sorted(self.rounds)[-max(1, room // _ROUND_COLUMN):] if self.rounds else []
        table = Table(box=None, padding=(0, 1), show_edge=False, expand=False, header_style="bold")
        table.add_column("stage", no_wrap=True, max_width=name_width, overflow="ellipsis")
        table.add_column("now", justify="center", no_wrap=True)
        for r in shown:
            table.add_column(f"R{r}", justify="right", no_wrap=True)
        for i, name in enumerate(self.stage_names):
            reached = self.episode is not None and i < len(self.episode) and self.episode[i]
            mark = Text("✓" if reached else "·", self.get_component_rich_style(
                "scoreboard--reached" if reached else "scoreboard--pending"))
            rates = [percent(self.rounds[r][1][i] if i < len(self.rounds[r][1]) else None) for r in shown]
            table.add_row(Text(name), mark, *rates)
        table.add_row(Text("success", "bold"), "", *(Text(percent(self.rounds[r][0]), "bold") for r in shown))
        return table
