"""The start screen: a new session, resume an unfinished one, or review."""

from __future__ import annotations

from pathlib import Path

from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Grid, Horizontal, Vertical, VerticalScroll
from textual.screen import Screen
from textual.widgets import Button, DataTable, Footer, Label, Select, Static

from aia_engine.data.session import KEYBOARD_TEACHER
from aia_engine.protocol import SettingInfo
from aia_tui.catalog import CatalogError
from aia_tui.colour import hint as colour_hint
from aia_tui.components.fields import CountField
from aia_tui.components.fills_terminal import FillsTerminal
from aia_tui.components.tables import FittedTable, fit_tail
from aia_tui.messages import CatalogFailed, CatalogLoaded, SessionsListed
from aia_tui.safe_text import markup_safe, one_line, plain
from aia_tui.sessions import SessionSummary, list_sessions

KEYBOARD = KEYBOARD_TEACHER
COLOURS = [("auto (COLORTERM)", "auto"), ("truecolor", "truecolor"), ("256 colours", "256")]
CAMERAS = [("wrist and scene", "both"), ("wrist only", "wrist")]  # the scene view is the operator's only
NONE_KNOWN = ""  # the value of the Task and Method lists' placeholder, before (or without) the catalog
LOADING = ("loading…", NONE_KNOWN)
SESSION_COLUMNS = (("session", 20, 10), ("state", 16, 14), ("task", 13, 6), ("method", 8, 4))
NARROW_LEAVES_OUT = ("method", "task")  # the highlighted session's summary below the table names them


def option_key(setting: SettingInfo) -> str:
    """The engine option a setting's field gives (``demos`` for initial_demos, from ``--demos``)."""
    return setting.option.removeprefix("--").replace("-", "_")


def session_status(summary: SessionSummary) -> Text:
    if summary.problem:
        return Text(f"damaged: {one_line(summary.problem)}", "bold red")
    if summary.finished:
        return Text("finished")
    return Text(f"unfinished {summary.rounds_done}/{summary.rounds}")


class StartScreen(FillsTerminal, Screen):
    """Everything starts here; the app opens it unless told to start or review directly."""

    BINDINGS = [
        Binding("ctrl+s", "start", "Start new session"),
        Binding("r", "resume", "Resume selected"),
        Binding("e", "review", "Review sessions"),
        Binding("f5", "refresh", "Refresh list"),
        Binding("q", "app.quit_confirm", "Quit", show=False, tooltip="Quit (asks first)"),
    ]
    HELP = (
        "Start a new teaching session (the engine records demonstrations, pre-trains, then runs "
        "rounds you correct), resume one that stopped, or review finished ones."
    )

    def __init__(self, defaults: dict) -> None:
        super().__init__()
        self.defaults = defaults
        self.sessions: list[SessionSummary] = []
        self.catalog = None

    def compose(self) -> ComposeResult:
        yield Static("[b]AIA Studio[/b] · teach a robot in rounds", id="start-title")
        with Horizontal(id="start-columns"):
            with Vertical(id="new-session") as new:
                new.border_title = "New session"
                with Grid(id="new-form"):
                    yield Label("Task")
                    yield Select([LOADING], id="task", allow_blank=False, disabled=True, compact=True)
                    yield Label("Method")
                    yield Select([LOADING], id="method", allow_blank=False, disabled=True, compact=True)
                    yield Label("Teacher")
                    yield Select([("you (keyboard)", KEYBOARD)], id="teacher", value=KEYBOARD,
                                 allow_blank=False, compact=True)
                    yield Label("Cameras")
                    yield Select(CAMERAS, id="cameras", allow_blank=False, compact=True,
                                 value="wrist" if self.defaults.get("no_scene_camera") else "both")
                    yield Label("Colours")
                    yield Select(COLOURS, id="colours", allow_blank=False, compact=True,
                                 value=self.app.colours.choice)
                    # The session settings follow, as the catalog describes them (on_catalog_loaded).
                with VerticalScroll(id="start-notes"):  # what asks something of the operator first
                    yield Static(id="start-problem")
                    yield Static(id="colour-hint")
                    yield Static("", id="task-info")
                yield Button("Start (ctrl+s)", id="start", variant="primary", compact=True)
            with Vertical(id="sessions-box") as box:
                box.border_title = "Sessions"
                yield FittedTable(SESSION_COLUMNS, leave_out=NARROW_LEAVES_OUT, id="sessions", cursor_type="row",
                                  zebra_stripes=True)
                yield Static("", id="session-summary")
                with Horizontal(id="session-buttons"):
                    yield Button("Resume (r)", id="resume", compact=True)
                    yield Button("Review (e)", id="review", compact=True)
        yield Footer()

    def on_mount(self) -> None:
        self._show_colour_hint()
        self.load_catalog()
        self.action_refresh()

    def on_screen_resume(self) -> None:
        self.action_refresh()

    # -- loading -------------------------------------------------------------------------------

    @work(thread=True, exclusive=True, group="catalog")
    def load_catalog(self) -> None:
        try:
            self.post_message(CatalogLoaded(self.app.catalog_loader()))
        except CatalogError as exc:
            self.post_message(CatalogFailed(str(exc)))

    def on_catalog_loaded(self, message: CatalogLoaded) -> None:
        self.catalog = catalog = message.catalog
        tasks, methods = self.query_one("#task", Select), self.query_one("#method", Select)
        for select, value, valid in ((tasks, self.defaults.get("task"), catalog.tasks),
                                     (methods, self.defaults.get("method", "aia"), catalog.methods)):
            if valid:  # no blank entry: the list opens on real choices, one of them chosen
                select.set_options([(one_line(name), name) for name in valid])
                select.value = value if value in valid else next(iter(valid))
                select.disabled = False
            else:
                select.set_options([("none known", NONE_KNOWN)])
        self._add_setting_fields(catalog.settings)
        teacher = self.query_one("#teacher", Select)
        teacher.set_options([("you (keyboard)", KEYBOARD)] + [(f"scripted: {one_line(p)}", p) for p in catalog.profiles])
        teacher.value = self.defaults.get("teacher") if self.defaults.get("teacher") in catalog.profiles else KEYBOARD
        if self.focused in (None, teacher):  # focus fell past the disabled lists: the form starts at its top
            tasks.focus()
        self._describe()

    def _add_setting_fields(self, settings) -> None:
        """One field per session setting, with the schema's label, range, default (its start
        screen default where it has one) and help; a value given on the command line
        (`aia teach --demos 3`) is the field's default."""
        form = self.query_one("#new-form", Grid)
        for setting in settings:
            if form.query(f"#{setting.name}"):
                continue
            start = setting.default if setting.start_default is None else setting.start_default
            value = self.defaults.get(option_key(setting), start)
            form.mount(Label(setting.label),
                       CountField(value, setting.high, setting.label.lower(), low=setting.low,
                                  help=f"{setting.help} ({setting.option})", id=setting.name, compact=True))

    def on_catalog_failed(self, message: CatalogFailed) -> None:
        for select in self.query("#task, #method").results(Select):
            select.set_options([("cannot list", NONE_KNOWN)])
        self.query_one("#task-info", Static).update(f"[b]Cannot list tasks:[/b] {markup_safe(message.text)}")

    @work(thread=True, exclusive=True, group="sessions")
    def action_refresh(self) -> None:
        self.post_message(SessionsListed(list_sessions(self.app.sessions_root)))

    def on_sessions_listed(self, message: SessionsListed) -> None:
        self.sessions = sessions = message.sessions
        self.query_one("#sessions", FittedTable).show(lambda widths: [
            ((Text(one_line(s.name)), session_status(s), Text(one_line(s.task)), Text(one_line(s.method))), str(s.path))
            for s in sessions] or [((Text("none yet"), "", "", ""), None)])
        self.call_after_refresh(self._summarise_selected)

    @on(DataTable.RowHighlighted, "#sessions")
    def _session_highlighted(self) -> None:
        self._summarise_selected()

    def _summarise_selected(self) -> None:
        """The highlighted session in full, which a narrow row can only begin: its name, task,
        method and state, or what is wrong with it."""
        s = self._selected()
        summary = self.query_one("#session-summary", Static)
        if not self.sessions:  # the folder on a line of its own, its start cut off if need be
            folder, width = one_line(self.app.sessions_root), summary.content_size.width
            summary.update(f"No sessions yet: ctrl+s starts one, in\n{markup_safe(fit_tail(folder, width) if width else folder)}")
        elif s is None:
            summary.update("")
        elif s.problem:
            summary.update(f"[b]{markup_safe(one_line(s.name))}[/b]\n[red]damaged: {markup_safe(one_line(s.problem))}[/red]")
        else:
            summary.update(f"[b]{markup_safe(one_line(s.name))}[/b]\n{markup_safe(one_line(s.task))} · "
                           f"{markup_safe(one_line(s.method))} · {session_status(s).plain}")

    def report(self, problem: str) -> None:
        """Why the last start failed, kept in view, above the notes, until the next start."""
        box = self.query_one("#start-problem", Static)
        box.update(f"[b]Did not start:[/b] {markup_safe(problem)}")
        box.display = True
        self.query_one("#start-notes").scroll_home(animate=False)

    # -- the form -------------------------------------------------------------------------------

    @on(Select.Changed, "#colours")
    def _colours_changed(self, event: Select.Changed) -> None:
        if event.value != self.app.colours.choice:
            self.app.set_colours(str(event.value))
        self._show_colour_hint()

    def _show_colour_hint(self) -> None:
        """What the colour guess asks of the operator; no line at all when it asks nothing."""
        hint = self.query_one("#colour-hint", Static)
        text = colour_hint(self.app.colours)
        hint.update(markup_safe(text))
        hint.display = bool(text)

    @on(Select.Changed)
    def _describe(self) -> None:
        if self.catalog is None:
            return
        task, method = self.query_one("#task", Select).value, self.query_one("#method", Select).value
        lines = []
        if task in self.catalog.tasks:
            info = self.catalog.tasks[task]
            lines.append(markup_safe(info.description))
            lines.append("stages: " + " → ".join(markup_safe(one_line(s)) for s in info.stages))
        if method in self.catalog.methods:
            lines.append(f"[b]{markup_safe(one_line(method))}[/b]: {markup_safe(self.catalog.methods[method])}")
        teacher = self.query_one("#teacher", Select).value
        if teacher in self.catalog.profiles:
            lines.append(f"teacher: {markup_safe(self.catalog.profiles[teacher])}")
        self.query_one("#task-info", Static).update("\n".join(lines))

    def _form(self) -> dict | None:
        task, method = self.query_one("#task", Select).value, self.query_one("#method", Select).value
        if self.catalog is None or task not in self.catalog.tasks or method not in self.catalog.methods:
            self.notify("Choose a task and a method first.", severity="warning")
            return None
        options = {"task": task, "method": method, "teacher": self.query_one("#teacher", Select).value}
        for setting in self.catalog.settings:
            count = self.query_one(f"#{setting.name}", CountField)
            if count.count is None:
                self.notify(count.rule, severity="error", markup=False)
                count.focus()
                return None
            options[option_key(setting)] = count.count
        if self.query_one("#cameras", Select).value == "wrist":
            options["no_scene_camera"] = True
        return options

    def _selected(self) -> SessionSummary | None:
        table = self.query_one("#sessions", DataTable)
        if not self.sessions or table.cursor_row is None or table.cursor_row >= len(self.sessions):
            return None
        return self.sessions[table.cursor_row]

    # -- actions -------------------------------------------------------------------------------

    def action_start(self) -> None:
        options = self._form()
        if options is not None:
            self.query_one("#start-problem", Static).display = False
            self.app.start_session(options)

    def action_resume(self) -> None:
        summary = self._selected()
        if summary is None:
            self.notify("Select a session to resume.", severity="warning")
        elif summary.problem:
            self.notify(f"{one_line(summary.name)} is damaged: {plain(summary.problem)}", severity="error", markup=False)
        elif summary.finished:
            self.notify(f"{one_line(summary.name)} is finished; open it in review (e).", severity="warning", markup=False)
        else:
            self.app.resume_session(Path(summary.path))

    def action_review(self) -> None:
        summary = self._selected()
        self.app.open_review(summary.path if summary and not summary.problem else None)

    @on(Button.Pressed, "#start")
    def _start_pressed(self) -> None:
        self.action_start()

    @on(Button.Pressed, "#resume")
    def _resume_pressed(self) -> None:
        self.action_resume()

    @on(Button.Pressed, "#review")
    def _review_pressed(self) -> None:
        self.action_review()
