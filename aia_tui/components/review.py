"""The review screen: sessions, a session's rounds (success and stage rates over rounds), its
episodes with their control timelines, frame-by-frame playback of an episode, charts of what
the policy learned (success with its interval, stages, training loss), and the evaluation
episodes each round kept, played beside a teaching episode of the same round."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rich.console import Group
from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.message import Message
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Static, TabbedContent, TabPane

from aia_engine.data.episode import EpisodeFileError
from aia_tui.components.camera import CameraView, FrameCanvas
from aia_tui.components.charts import rounds_table, stages_table
from aia_tui.components.export import ExportScreen
from aia_tui.components.fills_terminal import FillsTerminal
from aia_tui.components.learning import LossChart, StageChart, SuccessChart
from aia_tui.components.scoreboard import percent
from aia_tui.components.start import session_status
from aia_tui.components.tables import FittedTable, fit_tail
from aia_tui.components.timeline import ControlTimeline, timeline_text
from aia_tui.messages import (
    PlaybackFailed,
    PlaybackLoaded,
    SessionRead,
    SessionReadFailed,
    SessionsListed,
)
from aia_tui.safe_text import markup_safe, one_line, plain
from aia_tui.sessions import (
    CONTROL_KINDS,
    DEMO,
    EpisodeSummary,
    KeptEvaluation,
    KeptHeader,
    LossCurve,
    Playback,
    SessionDetail,
    SessionReadError,
    SessionSummary,
    episode_controls,
    kept_header,
    list_sessions,
    load_kept_playback,
    load_playback,
    loss_curves,
    read_session,
)

TIMELINE_CELLS = 32
# (label, width wanted, least width): narrower terminals shrink the columns with most to spare
SESSION_COLUMNS = (("date", 11, 11), ("session", 20, 8), ("task", 13, 6), ("method", 8, 4), ("rounds", 6, 6),
                   ("best", 5, 5), ("state", 22, 10))
EPISODE_COLUMNS = (("episode", 8, 6), ("outcome", 10, 7), ("steps", 5, 5), ("take-overs", 10, 5), ("N_cor", 5, 5),
                   ("control timeline", TIMELINE_CELLS, 12))
KEPT_COLUMNS = (("round", 5, 5), ("evaluation", 10, 6), ("seed", 10, 6), ("outcome", 10, 7), ("steps", 5, 5),
                ("frames", 6, 6))
PLAY_HZ = 20


@dataclass
class LearningRead(Message):
    """What a session's policy learned, read off the event loop: the loss per epoch of each
    round (and why a round has none), and the header of each kept evaluation episode (or why
    it is refused)."""

    path: Path
    curves: tuple[LossCurve, ...]
    loss_problems: dict[int, str]
    kept: dict[tuple[int, int], KeptHeader | str]


@dataclass
class ComparisonLoaded(Message):
    """A kept evaluation episode and a teaching episode of its round, ready to play side by side
    (the teaching one None, with the reason in ``problem``, where it cannot be played)."""

    kept: KeptEvaluation
    playback: Playback
    teaching: EpisodeSummary | None
    teaching_playback: Playback | None
    problem: str | None = None


class PlaybackPane(Vertical, can_focus=True):
    """An episode's frames: scrub with the arrow keys, play and pause with space."""

    BINDINGS = [
        Binding("left", "step(-1)", "Previous frame"),
        Binding("right", "step(1)", "Next frame"),
        Binding("shift+left,pageup", "step(-10)", "Back 10", show=False),
        Binding("shift+right,pagedown", "step(10)", "Forward 10", show=False),
        Binding("home", "jump(0)", "First frame", show=False),
        Binding("end", "jump(-1)", "Last frame", show=False),
        Binding("space", "play", "Play/pause"),
    ]

    def __init__(self, placeholder: str = "choose an episode (Episodes tab)", **kwargs) -> None:
        super().__init__(**kwargs)
        self.placeholder = placeholder
        self.playback: Playback | None = None
        self.label = ""
        self.position = 0
        self._player = None

    def compose(self) -> ComposeResult:
        with Horizontal(id="playback-views"):
            yield CameraView("wrist", placeholder=self.placeholder, id="review-wrist")
            yield CameraView("scene", placeholder="", id="review-scene")
        with Vertical(id="playback-timeline-box") as box:
            box.border_title = "control timeline"
            yield ControlTimeline(legend=(DEMO, "agent", "operator", "idle", "bad"), id="playback-timeline")
        yield Static("", id="playback-info")

    def load(self, label: str, playback: Playback) -> None:
        if self._player is not None:
            self.action_play()  # stop the episode that was playing
        self.playback, self.label = playback, label
        self.query_one("#playback-timeline", ControlTimeline).set_kinds(list(playback.controls))
        scene = self.query_one("#review-scene", CameraView).canvas
        if playback.scene_frames is None:
            scene.clear("no scene frames in this episode")
        self.action_jump(0)

    def action_step(self, delta: int) -> None:
        if self.playback is not None:
            self.action_jump(min(max(self.position + delta, 0), self.playback.length - 1))

    def action_jump(self, position: int) -> None:
        playback = self.playback
        if playback is None or playback.length == 0:
            return
        self.position = position % playback.length
        t = self.position
        self.query_one("#review-wrist", CameraView).canvas.show(playback.frames[t], key=(self.label, "wrist", t))
        if playback.scene_frames is not None:
            self.query_one("#review-scene", CameraView).canvas.show(playback.scene_frames[t], key=(self.label, "scene", t))
        self.query_one("#playback-timeline", ControlTimeline).cursor = t
        reached = [markup_safe(one_line(n)) for n, s in zip(playback.stage_names, playback.stages[t]) if s]
        self.query_one("#playback-info", Static).update(
            f"[b]{markup_safe(one_line(self.label))}[/b] · step {playback.step_number(t)}/{playback.total_steps} · "
            f"{playback.controls[t]} · "
            f"{'success' if playback.success else 'no success'}\nstages reached: {', '.join(reached) or 'none'}"
        )

    def clear(self, why: str) -> None:
        """Nothing to play: ``why`` shown in its place."""
        if self._player is not None:
            self.action_play()
        self.playback, self.label = None, ""
        self.query_one("#review-wrist", CameraView).canvas.clear(why)
        self.query_one("#review-scene", CameraView).canvas.clear("")
        self.query_one("#playback-timeline", ControlTimeline).set_kinds([])
        self.query_one("#playback-info", Static).update("")

    @property
    def playing(self) -> bool:
        return self._player is not None

    def action_play(self) -> None:
        if self._player is not None:
            self._player.stop()
            self._player = None
        elif self.playback is not None:
            if self.position >= self.playback.length - 1:
                self.action_jump(0)
            self._player = self.set_interval(1 / PLAY_HZ, self._advance)

    def _advance(self) -> None:
        if self.playback is None or self.position >= self.playback.length - 1:
            self.action_play()
        else:
            self.action_step(1)


class ReviewScreen(FillsTerminal, Screen):
    DEFAULT_CSS = """
    #charts-top { height: 1fr; min-height: 17; }
    #charts-top > * { width: 1fr; height: 100%; }
    #review-kept { height: 7; }
    #kept-detail { height: auto; max-height: 3; padding: 0 1; color: $text-muted; }
    #compare-views { height: 1fr; }
    #compare-views PlaybackPane { width: 1fr; border: round $primary; }
    #compare-views PlaybackPane:focus-within { border: round $accent; }
    """
    BINDINGS = [
        Binding("1", "tab('sessions')", "Sessions"),
        Binding("2", "tab('rounds')", "Rounds"),
        Binding("3", "tab('episodes')", "Episodes"),
        Binding("4", "tab('playback')", "Playback"),
        Binding("5", "tab('charts')", "Charts", show=False),
        Binding("6", "tab('evaluations')", "Evaluations", show=False),
        Binding("t", "next_teaching", "Next teaching episode", show=False),
        Binding("p", "play_both", "Play both", show=False),
        Binding("ctrl+e", "export", "Export"),
        Binding("f5", "refresh", "Refresh", show=False),
        Binding("escape", "back", "Back"),
        Binding("q", "app.quit_confirm", "Quit", show=False, tooltip="Quit (asks first)"),
    ]
    HELP = (
        "Choose a session (enter) to see its rounds and episodes; choose an episode (enter) to "
        "play it back frame by frame. A damaged session says what is wrong in its row. "
        "Charts (5) draws success per round with its 95% interval, the stages reached per round and the "
        "training loss per epoch. Evaluations (6) lists the evaluation episodes each round kept (every 2nd "
        "step): enter plays one beside a teaching episode of the same round (the demonstrations for "
        "pre-training); t takes the round's next teaching episode, p plays both, space the focused one. "
        "Export writes the session's summary as Markdown, HTML, JSON or CSV."
    )

    def __init__(self, session: Path | None = None) -> None:
        super().__init__()
        self.initial = Path(session) if session else None
        self.sessions: list[SessionSummary] = []
        self.highlighted: SessionSummary | None = None
        self.detail: SessionDetail | None = None
        self.kept_headers: dict[tuple[int, int], KeptHeader | str] = {}
        self.compared: tuple[KeptEvaluation, EpisodeSummary | None] | None = None

    def compose(self) -> ComposeResult:
        yield Static("[b]AIA Studio[/b] · review", id="review-title")
        with TabbedContent(id="review-tabs", initial="sessions"):
            with TabPane("Sessions", id="sessions"):
                yield FittedTable(SESSION_COLUMNS, id="review-sessions", cursor_type="row", zebra_stripes=True)
                yield Static("", id="session-detail")
            with TabPane("Rounds", id="rounds"):
                with VerticalScroll():
                    yield Static("choose a session first", id="rounds-chart")
            with TabPane("Episodes", id="episodes"):
                yield FittedTable(EPISODE_COLUMNS, id="review-episodes", cursor_type="row", zebra_stripes=True)
            with TabPane("Playback", id="playback"):
                yield PlaybackPane(id="playback-pane")
            with TabPane("Charts", id="charts"):
                with VerticalScroll(id="charts-scroll"):
                    with Horizontal(id="charts-top"):
                        yield SuccessChart(id="success-chart")
                        yield StageChart(id="stage-chart")
                    yield LossChart(id="loss-chart")
            with TabPane("Evaluations", id="evaluations"):
                yield FittedTable(KEPT_COLUMNS, id="review-kept", cursor_type="row", zebra_stripes=True)
                yield Static("", id="kept-detail")
                with Horizontal(id="compare-views"):
                    yield PlaybackPane(placeholder="choose an evaluation episode (enter)", id="compare-eval")
                    yield PlaybackPane(placeholder="", id="compare-teach")
        yield Footer()

    def on_mount(self) -> None:
        sessions = self.query_one("#review-sessions", DataTable)
        self.action_refresh()
        if self.initial is None:
            sessions.focus()
        else:
            # Not focusing the sessions table: its pane would take the tab back from Rounds
            # whenever the focus event lands after the session has been read.
            self.open_session(self.initial)

    def on_screen_suspend(self) -> None:
        for canvas in self.query(FrameCanvas):
            canvas.forget_graphics()

    # -- sessions -------------------------------------------------------------------------------

    @work(thread=True, exclusive=True, group="sessions")
    def action_refresh(self) -> None:
        self.post_message(SessionsListed(list_sessions(self.app.sessions_root)))

    def on_sessions_listed(self, message: SessionsListed) -> None:
        self.sessions = sessions = message.sessions
        empty = [(("", Text(f"no sessions in {one_line(self.app.sessions_root)}"), "", "", "", "", ""), None)]
        self.query_one("#review-sessions", FittedTable).show(lambda widths: [
            ((Text(one_line(s.created[5:16].replace("T", " "))), Text(one_line(s.name)), Text(one_line(s.task)),
              Text(one_line(s.method)), f"{s.rounds_done}/{s.rounds}" if not s.problem else "",
              percent(s.best_success) if not s.problem else "", session_status(s)), str(s.path))
            for s in sessions] or empty)

    @on(DataTable.RowHighlighted, "#review-sessions")
    def _session_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.cursor_row < len(self.sessions):
            self.highlighted = self.sessions[event.cursor_row]
            self._show_session_detail()

    def on_resize(self) -> None:
        self.call_after_refresh(self._show_session_detail)  # once the detail has its new width

    def _show_session_detail(self) -> None:
        """The whole story of the highlighted session, which its row can only begin: its path on
        one line (its start cut off if need be), so that what follows is never pushed out of view."""
        s = self.highlighted
        if s is None:
            return
        box = self.query_one("#session-detail", Static)
        path = one_line(s.path)
        detail = f"[b]{markup_safe(fit_tail(path, box.content_size.width) if box.content_size.width else path)}[/b]\n"
        if s.problem:
            detail += f"damaged: {markup_safe(s.problem)}"
        else:
            detail += f"teacher {markup_safe(one_line(s.teacher))} · {s.rounds_done}/{s.rounds} rounds · enter: open"
        box.update(detail)

    @on(DataTable.RowSelected, "#review-sessions")
    def _session_chosen(self, event: DataTable.RowSelected) -> None:
        if event.cursor_row < len(self.sessions):
            summary = self.sessions[event.cursor_row]
            if summary.problem:
                self.notify(f"{one_line(summary.name)}: {plain(summary.problem)}", title="damaged session", severity="error",
                            markup=False)
            else:
                self.open_session(summary.path)

    @work(thread=True, exclusive=True, group="session")
    def open_session(self, path: Path) -> None:
        try:
            detail = read_session(path)
        except SessionReadError as exc:
            self.post_message(SessionReadFailed(Path(path), str(exc)))
            return
        timelines: dict[tuple[int, int], list[str] | str] = {}
        for episode in detail.episodes:
            if episode.round == 0:
                timelines[(0, episode.index)] = [DEMO] * episode.length
                continue
            try:
                timelines[(episode.round, episode.index)] = episode_controls(episode.file)
            except EpisodeFileError as exc:
                timelines[(episode.round, episode.index)] = exc.problem
        self.post_message(SessionRead(detail, timelines))

    def on_session_read_failed(self, message: SessionReadFailed) -> None:
        self.notify(plain(message.text), title="cannot open session", severity="error", markup=False)

    def on_session_read(self, message: SessionRead) -> None:
        self.detail = detail = message.detail
        s = detail.summary
        self.query_one("#review-title", Static).update(
            f"[b]AIA Studio[/b] · review · {markup_safe(one_line(s.name))} · {markup_safe(one_line(s.task))} · "
            f"{markup_safe(one_line(s.method))} · teacher {markup_safe(one_line(s.teacher))}"
        )
        variables = self.app.theme_variables
        chart = Group(
            Text("Success per round (evaluation)", style="bold"),
            rounds_table(detail.rounds, variables.get("success", "green")),
            Text(""),
            Text("Stage success over rounds (Table II): a stage counts once all before it did", style="bold"),
            stages_table(detail.rounds, detail.stage_names, variables.get("accent", "cyan")),
        ) if detail.rounds else Text("no evaluated rounds yet")
        self.query_one("#rounds-chart", Static).update(chart)
        colours = {kind: variables.get(f"control-{kind}", "") for kind in CONTROL_KINDS}
        timelines = message.timelines

        def rows(widths: list[int]):
            for e in detail.episodes:
                timeline = timelines.get((e.round, e.index), [])
                cell = Text(f"damaged: {one_line(timeline)}", "bold red") if isinstance(timeline, str) else \
                    timeline_text(timeline, widths[-1], colours)
                outcome = "demo" if e.round == 0 else ("success" if e.success else "no success")
                yield ((one_line(e.label), outcome, str(e.length), str(e.interventions) if e.round else "",
                        str(e.n_cor) if e.round else "", cell), f"{e.round}:{e.index}")

        self.query_one("#review-episodes", FittedTable).show(lambda widths: list(rows(widths)))
        self.query_one(SuccessChart).show(detail.rounds)
        self.query_one(StageChart).show(detail.rounds, detail.stage_names)
        self.query_one(LossChart).show(())
        self.kept_headers = {}
        self._show_kept()
        self.read_learning(detail)
        self.query_one(TabbedContent).active = "rounds"

    # -- what the policy learned ---------------------------------------------------------------

    @work(thread=True, exclusive=True, group="learning")
    def read_learning(self, detail: SessionDetail) -> None:
        rounds = sorted({r.round for r in detail.rounds})
        curves, problems = loss_curves(detail.summary.path, rounds)
        kept: dict[tuple[int, int], KeptHeader | str] = {}
        for k in detail.kept:
            try:
                kept[(k.round, k.index)] = kept_header(k)
            except EpisodeFileError as exc:
                kept[(k.round, k.index)] = exc.problem
        self.post_message(LearningRead(detail.summary.path, curves, problems, kept))

    def on_learning_read(self, message: LearningRead) -> None:
        if self.detail is None or message.path != self.detail.summary.path:
            return  # another session was opened meanwhile
        self.query_one(LossChart).show(message.curves)
        self.kept_headers = message.kept
        self._show_kept()

    def _show_kept(self) -> None:
        kept = self.detail.kept if self.detail else ()

        def rows(widths: list[int]):
            for k in kept:
                header = self.kept_headers.get((k.round, k.index))
                where = ("pre" if k.round == 0 else str(k.round), f"episode {k.index}")
                if isinstance(header, str):
                    yield ((*where, "", Text("damaged", "bold red"), "", ""), f"{k.round}:{k.index}")
                elif header is None:
                    yield ((*where, "…", "", "", ""), f"{k.round}:{k.index}")
                else:
                    yield ((*where, str(header.seed), "success" if header.success else "no success", str(header.length),
                            str(header.frames)), f"{k.round}:{k.index}")

        table = self.query_one("#review-kept", FittedTable)
        table.show(lambda widths: list(rows(widths)))
        self._show_kept_detail(table.cursor_row)

    @on(DataTable.RowHighlighted, "#review-kept")
    def _kept_highlighted(self, event: DataTable.RowHighlighted) -> None:
        self._show_kept_detail(event.cursor_row)

    def _show_kept_detail(self, row: int) -> None:
        """The highlighted kept episode's file, or in full why it is refused."""
        kept = self.detail.kept if self.detail else ()
        if not 0 <= row < len(kept):
            self.query_one("#kept-detail", Static).update(
                "no evaluation episodes were kept in this session (it was run before evaluations kept any, "
                "or no round has been evaluated yet)" if self.detail else "choose a session first")
            return
        k = kept[row]
        header = self.kept_headers.get((k.round, k.index))
        where = f"{one_line(k.file.relative_to(self.detail.summary.path))}"
        if isinstance(header, str):
            text = Text(f"{where}: damaged: {one_line(header)}")
        else:
            text = Text(f"{where} · enter: play it beside a teaching episode of its round")
        self.query_one("#kept-detail", Static).update(text)

    @on(DataTable.RowSelected, "#review-kept")
    def _kept_chosen(self, event: DataTable.RowSelected) -> None:
        if self.detail is not None and event.cursor_row < len(self.detail.kept):
            kept = self.detail.kept[event.cursor_row]
            teaching = self.detail.teaching_episodes(kept.round)
            self.load_comparison(kept, teaching[0] if teaching else None)

    def action_next_teaching(self) -> None:
        """The next teaching episode of the compared round beside its evaluation episode."""
        if self.detail is None or self.compared is None or self.compared[1] is None:
            return
        kept, current = self.compared
        teaching = self.detail.teaching_episodes(kept.round)
        self.load_comparison(kept, teaching[(teaching.index(current) + 1) % len(teaching)])

    @work(thread=True, exclusive=True, group="playback")
    def load_comparison(self, kept: KeptEvaluation, teaching: EpisodeSummary | None) -> None:
        try:
            playback = load_kept_playback(kept)
        except EpisodeFileError as exc:
            self.post_message(PlaybackFailed(str(exc)))
            return
        teaching_playback, problem = None, None
        if teaching is None:
            problem = "no teaching episode in this round yet"
        else:
            try:
                teaching_playback = load_playback(teaching.file)
            except EpisodeFileError as exc:
                problem = exc.problem
        self.post_message(ComparisonLoaded(kept, playback, teaching, teaching_playback, problem))

    def on_comparison_loaded(self, message: ComparisonLoaded) -> None:
        self.compared = (message.kept, message.teaching)
        self.query_one(TabbedContent).active = "evaluations"
        policy = "pre-training" if message.kept.round == 0 else f"round {message.kept.round}"
        evaluation = self.query_one("#compare-eval", PlaybackPane)
        evaluation.border_title = f"evaluation · policy of {policy}"
        evaluation.load(message.kept.label, message.playback)
        teaching = self.query_one("#compare-teach", PlaybackPane)
        if message.teaching_playback is not None and message.teaching is not None:
            teaching.border_title = f"teaching: {one_line(message.teaching.label)}"
            teaching.load(message.teaching.label, message.teaching_playback)
        else:
            teaching.border_title = "teaching"
            teaching.clear(message.problem or "")
            if message.teaching is not None:
                self.notify(f"{one_line(message.teaching.label)}: {plain(message.problem)}",
                            title="cannot play the teaching episode", severity="error", markup=False)
        evaluation.focus()

    def action_play_both(self) -> None:
        """Play (or pause) the evaluation episode and the teaching episode together."""
        panes = [p for p in (self.query_one("#compare-eval", PlaybackPane), self.query_one("#compare-teach", PlaybackPane))
                 if p.playback is not None]
        playing = any(p.playing for p in panes)
        for pane in panes:
            if pane.playing == playing:
                pane.action_play()

    # -- episodes -------------------------------------------------------------------------------

    @on(DataTable.RowSelected, "#review-episodes")
    def _episode_chosen(self, event: DataTable.RowSelected) -> None:
        if self.detail is not None and event.cursor_row < len(self.detail.episodes):
            episode = self.detail.episodes[event.cursor_row]
            self.load_episode(episode.label, episode.file)

    @work(thread=True, exclusive=True, group="playback")
    def load_episode(self, label: str, path: Path) -> None:
        try:
            self.post_message(PlaybackLoaded(label, load_playback(path)))
        except EpisodeFileError as exc:
            self.post_message(PlaybackFailed(str(exc)))

    def on_playback_loaded(self, message: PlaybackLoaded) -> None:
        self.query_one(TabbedContent).active = "playback"
        pane = self.query_one("#playback-pane", PlaybackPane)
        pane.load(message.label, message.playback)
        pane.focus()

    def on_playback_failed(self, message: PlaybackFailed) -> None:
        self.notify(plain(message.text), title="cannot play the episode", severity="error", markup=False)

    # -- actions -------------------------------------------------------------------------------

    def action_tab(self, tab: str) -> None:
        self.query_one(TabbedContent).active = tab
        target = {"sessions": "#review-sessions", "episodes": "#review-episodes", "playback": "#playback-pane",
                  "evaluations": "#review-kept"}
        if tab in target:
            self.query_one(target[tab]).focus()

    def action_export(self) -> None:
        if self.detail is None:
            self.notify("Open a session first (Sessions tab, enter).", severity="warning")
            return
        self.app.push_screen(ExportScreen(self.detail.summary.path))

    def action_back(self) -> None:
        if len(self.app.screen_stack) > 2:
            self.app.pop_screen()
        else:
            self.app.action_quit_confirm()
