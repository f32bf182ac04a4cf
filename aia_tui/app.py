"""The AIA Studio terminal app and its entry points, ``run_teach`` and ``run_review``.

The app owns what outlives a screen: the engine client, the graphics mode, the themes and the
remembered settings. Screens live in ``aia_tui.components``; blocking work (starting the
engine, reading sessions, encoding frames) runs in workers that report back by messages.
"""

from __future__ import annotations

import asyncio
import os
import signal
import sys
from collections.abc import Mapping
from pathlib import Path

from rich.console import COLOR_SYSTEMS
from textual import events, work
from textual.app import App
from textual.binding import Binding
from textual.geometry import Size
from textual.screen import ModalScreen
from textual.theme import ThemeProvider

from aia_engine.data.locations import sessions_dir as default_sessions_dir
from aia_engine.errors import AiaError
from aia_engine.text import visible
from aia_tui.catalog import load_catalog
from aia_tui.colour import resolve as resolve_colours
from aia_tui.components.camera import FrameCanvas
from aia_tui.components.dialogs import EngineDiedScreen, QuitScreen, TooSmallScreen
from aia_tui.components.fills_terminal import BlankScreen
from aia_tui.components.help import HelpScreen, KeysProvider, key_actions
from aia_tui.components.palette import Palette
from aia_tui.components.review import ReviewScreen
from aia_tui.components.start import StartScreen
from aia_tui.components.teach import TeachScreen
from aia_tui.graphics import check_mode
from aia_tui.graphics.detect import Capabilities, choose_mode, next_mode, query_terminal
from aia_tui.hangup import CHECK_INTERVAL_S, HANGUP_STATUS, HangupSafeDriver, detach_terminal, hung_up
from aia_tui.messages import EngineStartFailed, EngineStarted
from aia_tui.safe_text import plain
from aia_tui.settings import (
    CHECKOUT_THEMES,
    INSTALLED_THEMES,
    DEFAULT_THEME,
    SETTINGS_FILE,
    Settings,
    UnknownThemeError,
    config_dir,
    read_themes,
)

MIN_SIZE = (80, 24)


def too_small(size: Size) -> bool:
    """Below the size every screen's layout is made for."""
    return size.width < MIN_SIZE[0] or size.height < MIN_SIZE[1]


def _engine_client():
    from aia_tui.client import EngineClient  # spawns processes: only needed once a session starts

    return EngineClient


class AiaApp(App[int]):
    CSS_PATH = "styles/app.tcss"
    TITLE = "AIA Studio"
    BINDINGS = [
        Binding("ctrl+q", "quit_confirm", "Quit", priority=True, tooltip="Quit (asks first)"),
        Binding("f1,question_mark", "help", "Help", tooltip="Every key of this screen"),
        Binding("v", "switch_graphics", "Graphics", show=False,
                tooltip="Switch the camera graphics: kitty, sixel, half-blocks"),
    ]
    COMMANDS = App.COMMANDS | {KeysProvider}

    def __init__(
        self,
        *,
        start: dict | None = None,
        review: Path | bool | None = None,
        resume: Path | None = None,
        engine_options: dict | None = None,
        sessions_dir: Path | str | None = None,
        graphics: str = "auto",
        capabilities: Capabilities | None = None,
        theme: str | None = None,
        settings_path: Path | None = None,
        theme_dirs: list[Path] | None = None,
        client_factory=None,
        catalog_loader=load_catalog,
        color: str | None = None,
        environ: Mapping[str, str] | None = None,
    ) -> None:
        """``start``: the options of a session to start at once (else the start screen opens);
        ``review``: open the review screen (on a session when given a path); ``resume``: continue
        that session at once."""
        super().__init__(driver_class=HangupSafeDriver)
        self.start_options, self.review_target, self.resume_target = start, review, resume
        self.current_session: str | None = None  # the session being taught, until it finishes
        self.engine_died = False
        self.size_checked = False  # on_mount has checked the terminal's size
        self.engine_options = {k: v for k, v in (engine_options or {}).items() if v is not None}
        self.sessions_root = default_sessions_dir(str(sessions_dir) if sessions_dir else None)
        if sessions_dir:
            self.engine_options["sessions_dir"] = str(sessions_dir)
        self.capabilities = capabilities or Capabilities()
        self.graphics_mode = choose_mode(graphics, self.capabilities)
        self.client_factory = client_factory
        self.catalog_loader = catalog_loader
        self.client = None
        self.failed = False
        self.terminal_gone = False  # the terminal hung up: the app ends without a word
        self.terminal_fds: list[int] = []  # the terminal's descriptors, once watched
        themes, self.theme_problems = read_themes(theme_dirs or [INSTALLED_THEMES, CHECKOUT_THEMES, config_dir() / "themes"])
        for t in themes:
            self.register_theme(t)
        self.settings_path = settings_path or config_dir() / SETTINGS_FILE
        self.settings = Settings.load(self.settings_path)
        name = theme or self.settings.theme or DEFAULT_THEME
        if name not in self.available_themes:
            if theme:
                raise UnknownThemeError(theme, sorted(self.available_themes))
            name = DEFAULT_THEME if DEFAULT_THEME in self.available_themes else "textual-dark"
        self.theme = name
        self.environ = os.environ if environ is None else environ
        self.colours = resolve_colours(color or self.settings.color or "auto", self.environ)
        self._apply_colours()

    def get_theme_variable_defaults(self) -> dict[str, str]:
        """Timeline colours for themes that do not set them (Textual's built-in ones)."""
        t = self.current_theme
        return {
            "control-agent": t.success or "#4ebf71", "control-operator": t.primary,
            "control-idle": "#808080", "control-bad": t.error or "#ba3c5b",
            "control-demo": t.secondary or t.accent or "#8a63d2", "control-none": t.panel or "#303030",
        }

    def get_default_screen(self) -> BlankScreen:
        return BlankScreen(id="_default")  # Textual's own, but dropping stale resizes as ours do

    def action_command_palette(self) -> None:
        if self.use_command_palette and not Palette.is_open(self):  # as Textual's, with our palette
            self.push_screen(Palette(id="--command-palette"))

    def search_themes(self) -> None:
        self.push_screen(Palette(providers=[ThemeProvider], placeholder="Search for themes…"))

    def on_mount(self) -> None:
        for problem in self.theme_problems:
            self.notify(plain(problem), title="theme not loaded", severity="warning", markup=False)
        defaults = {**self.engine_options, **(self.start_options or {})}
        if self.review_target:
            self.push_screen(ReviewScreen(self.review_target if isinstance(self.review_target, Path) else None))
        else:
            self.push_screen(StartScreen(defaults))
            if self.resume_target:
                self.resume_session(self.resume_target)
            elif self.start_options and self.start_options.get("task") and self.start_options.get("method"):
                self.start_session(self.start_options)
        self._check_size()
        self.size_checked = True
        self._watch_terminal()

    def _watch_terminal(self) -> None:
        """End the app when its terminal hangs up, by SIGHUP or found dead (aia_tui.hangup)."""
        stdin = sys.__stdin__
        if self.is_headless or stdin is None or not stdin.isatty():
            return
        fd = stdin.fileno()
        # taken now: once the terminal hangs up, isatty fails on it like every other ioctl
        self.terminal_fds = [f for f in (0, 1, 2) if os.isatty(f)]
        stream = getattr(self._driver, "stream", None)
        asyncio.get_running_loop().add_signal_handler(signal.SIGHUP, self.hang_up)
        self.set_interval(CHECK_INTERVAL_S,
                          lambda: (hung_up(fd) or getattr(stream, "failed", False)) and self.hang_up())

    def hang_up(self) -> None:
        """The terminal is gone: stop the engine as a confirmed quit does (every saved episode
        stays; the session can be resumed) and exit with the status SIGHUP would have left."""
        if self.terminal_gone:
            return
        self.terminal_gone = True
        detach_terminal(self.terminal_fds)
        self._ask_engine_to_quit()
        self.exit(HANGUP_STATUS)

    def _ask_engine_to_quit(self) -> None:
        """Tell a running engine to stop at its next safe point (the episode in progress goes;
        everything saved stays)."""
        if self.client is not None and self.client.alive:
            try:
                self.client.quit()
            except Exception:  # already gone: nothing to stop
                pass

    def watch_theme(self, name: str) -> None:
        if self.settings.theme != name:
            self.settings.theme = name
            self._remember("the theme")

    def _remember(self, what: str) -> None:
        """Save the settings; a failure only costs remembering ``what``, so it is a warning."""
        try:
            self.settings.save(self.settings_path)
        except OSError as exc:
            self.notify(f"could not remember {what}: {exc}", severity="warning", markup=False)

    # -- terminal size ---------------------------------------------------------------------------

    def on_resize(self, event: events.Resize) -> None:
        # This handler runs before Textual's own, which is what updates ``self.size``: the new
        # size is the event's (checking ``self.size`` here answered for the previous size).
        # The first one arrives before on_mount has pushed the first screen, which checks then.
        if self.size_checked:
            self._check_size(event.size)

    def _check_size(self, size: Size | None = None) -> None:
        size = size or self.size
        covering = [screen for screen in self.screen_stack if isinstance(screen, TooSmallScreen)]
        if not too_small(size):
            if isinstance(self.screen, TooSmallScreen):
                self.pop_screen()  # one under a dialog goes when the dialog does (on its resume)
        elif covering and (covering[-1] is self.screen or isinstance(self.screen, ModalScreen)):
            covering[-1].show(size)  # on top, or under a dialog (which fits any size)
        else:
            self.push_screen(TooSmallScreen(MIN_SIZE, size))

    # -- graphics -------------------------------------------------------------------------------

    def graphics_settings(self) -> tuple[str, str, tuple[int, int]]:
        """What frame canvases encode with: mode, half-block palette, cell size in pixels."""
        palette = "truecolor" if self.console.color_system == "truecolor" else "256"
        return self.graphics_mode, palette, self.capabilities.cell_px

    def graphics_name(self) -> str:
        mode, palette, _ = self.graphics_settings()
        return f"halfblock {palette}" if mode == "halfblock" else mode

    def write_terminal(self, sequence: str) -> None:
        """Raw output for graphics housekeeping (deleting kitty images)."""
        if self._driver is not None and not self.is_headless:
            self._driver.write(sequence)

    def action_switch_graphics(self) -> None:
        self.graphics_mode = next_mode(self.graphics_mode, self.capabilities)
        self._redraw_frames()
        self.notify(f"graphics: {self.graphics_name()}")

    def _redraw_frames(self) -> None:
        for screen in self.screen_stack:
            for canvas in screen.query(FrameCanvas):
                canvas.forget_graphics()
                canvas.redraw()

    # -- colours ----------------------------------------------------------------------------------

    def _apply_colours(self) -> None:
        """Textual draws through a Rich console that fixed its colour system from the
        environment when the app was made; the operator's choice replaces it."""
        self.console._color_system = COLOR_SYSTEMS[self.colours.system]

    def set_colours(self, choice: str) -> None:
        """The start screen's Colours setting: applied at once, remembered for next time."""
        self.colours = resolve_colours(choice, self.environ)
        self._apply_colours()
        self._redraw_frames()
        self.refresh(repaint=True)
        self.screen.refresh(repaint=True)
        if self.settings.color != choice:
            self.settings.color = choice
            self._remember("the colours")

    # -- the engine -----------------------------------------------------------------------------

    def start_session(self, options: dict) -> None:
        options = {**self.engine_options, **options}
        self.push_screen(TeachScreen(options))
        self._start_engine(options, None)

    def resume_session(self, path: Path) -> None:
        self.current_session = str(path)
        screen = TeachScreen({}, resuming=str(path))
        if isinstance(self.screen, TeachScreen):
            self.switch_screen(screen)
        else:
            self.push_screen(screen)
        self._start_engine({}, Path(path))

    @work(thread=True, exclusive=True, group="engine")
    def _start_engine(self, options: dict, resume: Path | None) -> None:
        factory = self.client_factory or _engine_client()
        try:
            client = factory.resume(resume) if resume else factory.start_new(**options)
        except Exception as exc:  # the client's own error, or anything from spawning the process
            self.post_message(EngineStartFailed(plain(str(exc))))
            return
        self.post_message(EngineStarted(client, options))

    def on_engine_started(self, message: EngineStarted) -> None:
        self._close_client()
        self.client = message.client
        if isinstance(self.screen, TeachScreen):
            self.screen.attach(message.client)
        else:
            self._close_client()

    def on_engine_start_failed(self, message: EngineStartFailed) -> None:
        self.failed = True
        if isinstance(self.screen, TeachScreen):
            self.pop_screen()
        for screen in self.screen_stack:
            if isinstance(screen, StartScreen):
                screen.report(message.text)
        self.notify(message.text, title="the engine did not start", severity="error", timeout=20, markup=False)

    def engine_stopped(self, screen: TeachScreen, client) -> None:
        """The engine process ended: after a finished session that is expected; else say so."""
        if screen.finished is not None and screen.failure is None:
            return
        self.failed = self.engine_died = True
        code = client.returncode
        summary = screen.failure or f"The engine process exited with status {code} in the middle of the session."
        session = screen.session

        def chosen(choice: str | None) -> None:
            if choice == "resume" and session:
                self.resume_session(Path(session))
            elif choice == "quit":
                self.exit(1)
            elif isinstance(self.screen, TeachScreen):
                self.pop_screen()  # back to the start screen beneath it

        self.push_screen(EngineDiedScreen(summary, client.stderr_tail(), session), chosen)

    def _close_client(self) -> None:
        client, self.client = self.client, None
        if client is not None:
            self._close_in_background(client)

    @work(thread=True, group="close")
    def _close_in_background(self, client) -> None:
        client.close()

    # -- screens --------------------------------------------------------------------------------

    def open_review(self, session: str | Path | None = None) -> None:
        self.push_screen(ReviewScreen(Path(session) if session else None))

    def action_help(self) -> None:
        screen = self.screen
        if isinstance(screen, HelpScreen):
            return
        title = {StartScreen: "start", TeachScreen: "teach", ReviewScreen: "review"}.get(type(screen), "AIA Studio")
        self.push_screen(HelpScreen(title, getattr(screen, "HELP", ""), key_actions(screen, every=True)))

    def action_quit_confirm(self) -> None:
        if isinstance(self.screen, QuitScreen):
            return
        detail = ("The episode in progress stops; every saved episode stays and the session can be resumed."
                  if self.client is not None and self.client.alive else "Nothing is lost: sessions are on disk.")

        def answered(yes: bool | None) -> None:
            if yes:
                self._ask_engine_to_quit()
                self.exit(1 if self.failed else 0)

        self.push_screen(QuitScreen(detail), answered)


def _run(app_args: dict, graphics: str, theme: str | None, color: str | None) -> int:
    try:
        check_mode(graphics)
        capabilities = query_terminal() if graphics != "halfblock" else Capabilities()
        app = AiaApp(graphics=graphics, theme=theme, capabilities=capabilities, color=color, **app_args)
    except AiaError as exc:
        print(f"aia: {exc}", file=sys.stderr)
        return 2
    return run_app(app)


def run_app(app: AiaApp, **run_options) -> int:
    """Run ``app`` (``run_options`` go to ``App.run``), stop its engine, and return the exit
    status; a failed run ends with what is kept and how to carry on, on stderr."""
    try:
        result = app.run(**run_options)
    finally:
        if app.client is not None:
            app.client.close()
    # A crash of the app leaves its status in return_code (Textual prints the traceback);
    # a deliberate exit after a failure gives it as the result.
    code = int(app.return_code or 0) or int(result or 0)
    if code and not app.terminal_gone:  # a hung-up terminal has nobody left to read it
        print(farewell(app), file=sys.stderr)
    return code


def farewell(app: AiaApp) -> str:
    """What a failed run says last: what stopped, what is kept, and how to carry on."""
    if app.return_code:
        what = "AIA Studio stopped because of an error in the app (above)."
    elif app.engine_died:
        what = "AIA Studio stopped after the engine did."
    else:
        what = "AIA Studio stopped after an error."
    session = app.current_session
    if not session:
        return f"{what} No session was being taught: nothing is lost."
    shown = visible(session)
    return (f"{what} Session {shown} keeps everything saved before: its demonstrations, the episodes that "
            f"ended, its checkpoints and evaluations (only the episode in progress is lost). "
            f"Carry on with: aia teach --resume {shown}")


def run_teach(task=None, method=None, teacher=None, graphics="auto", theme=None, sessions_dir=None, resume=None,
              color=None, **options) -> int:
    """`aia teach`: the start screen, or straight into a session when task and method are given
    (or into the stopped session ``resume``).

    ``options``: the session settings by their engine option (rounds, episodes_per_round, demos,
    eval_episodes, workers, pretrain_updates, finetune_epochs, seed; None: the start screen's
    default, the schema's). Returns the exit status.
    """
    start = {k: v for k, v in {"task": task, "method": method, "teacher": teacher or "keyboard"}.items() if v}
    start.update({k: v for k, v in options.items() if v is not None})
    return _run({"start": start, "sessions_dir": sessions_dir, "resume": Path(resume) if resume else None},
                graphics, theme, color)


def run_review(session=None, graphics="auto", theme=None, sessions_dir=None, color=None) -> int:
    """`aia review [SESSION]`: the sessions list, or that session's rounds. Returns the exit status."""
    return _run({"review": Path(session) if session else True, "sessions_dir": sessions_dir}, graphics, theme,
                color)
