"""The terminal app under the faults an operator meets: the terminal resized at any moment,
pasted pages of text, keys that arrive together, a crash, no terminal at all, names that try
to rearrange the screen. Pilot tests with the fakes of tests/tui_fakes.py, plus the CLI."""

from __future__ import annotations

import contextlib
import importlib
import inspect
import os
import pkgutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from rich.segment import Segment
from rich.style import Style
from textual import events
from textual._xterm_parser import XTermParser
from textual.geometry import Size
from textual.screen import Screen
from textual.strip import Strip
from textual.widgets import TabbedContent

from aia_engine.limits import MAX_EPISODES_PER_ROUND, MAX_ROUNDS
import aia_tui.components as components
from aia_tui.app import AiaApp, run_app
from aia_tui.components.camera import CameraView, FrameCanvas, place_strips
from aia_tui.components.dialogs import EngineDiedScreen, QuitScreen, TooSmallScreen
from aia_tui.components.export import ExportScreen
from aia_tui.components.fields import CountField, count_in_range
from aia_tui.components.fills_terminal import FillsTerminal
from aia_tui.components.palette import Palette
from aia_tui.components.review import PlaybackPane, ReviewScreen
from aia_tui.components.start import StartScreen
from aia_tui.components.tables import fit_columns, fit_tail, fit_widths
from aia_tui.components.teach import TeachScreen

sys.path.insert(0, str(Path(__file__).parent))
from test_tui import CATALOG, assert_laid_out, make_app, screen_text, step, sync, teach, until  # noqa: E402
from tui_fakes import FakeClient, make_session  # noqa: E402

ROOT = Path(__file__).parents[1]
SHRINK_AND_GROW = [(100, 30), (80, 24), (60, 18), (120, 40)]  # from 120x40, as the issue did


@pytest.fixture
def root(tmp_path) -> Path:
    FakeClient.instances.clear()
    return tmp_path / "sessions"


def notices(app) -> str:
    """The notifications the app has shown (toasts are drawn outside the screen's text)."""
    return "\n".join(n.message for n in app._notifications)


def words(text: str) -> str:
    """Screen text with its wrapping and frame undone, to look for a sentence in it."""
    for frame in "█▀▄│─╭╮╰╯":
        text = text.replace(frame, " ")
    return " ".join(text.split())


@contextlib.contextmanager
def hang_guard(seconds: float = 120.0):
    """Fails the test (an exception in the event loop) instead of hanging the suite when
    something blocks the app: a regular expression that backtracks checks for signals."""

    def hung(*_):
        raise TimeoutError(f"the app was still busy after {seconds:.0f} s")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


async def pictures_fit(pilot, screen) -> None:
    """Every camera picture has been re-encoded for the size its canvas has now."""
    canvases = [c for c in screen.query(FrameCanvas) if c.picture is not None and c.picture.cols]
    await until(pilot, lambda: all(c.picture.cols <= c.size.width and c.picture.rows <= c.size.height
                                   for c in canvases), timeout=15)


# -- item 1: resizing never crashes and the layout follows the terminal ---------------------------


def test_a_picture_larger_than_its_area_is_cut_to_fit():
    style = Style()
    rows = tuple(Strip([Segment(text)], 4) for text in ("abcd", "efgh", "ijkl"))
    assert [s.text for s in place_strips((), 3, 2, style)] == ["   ", "   "]
    assert [s.text for s in place_strips(rows, 6, 5, style)] == ["      ", " abcd ", " efgh ", " ijkl ", "      "]
    assert [s.text for s in place_strips(rows, 3, 2, style)] == ["fgh", "jkl"]  # centred, cut to fit
    assert [s.text for s in place_strips(rows, 2, 1, style)] == ["fg"]
    assert [s.text for s in place_strips(rows, 5, 0, style)] == []


def test_columns_give_way_where_they_have_most_to_spare():
    assert fit_widths([(10, 4), (6, 6), (8, 2)], 24) == [10, 6, 8]
    assert fit_widths([(10, 4), (6, 6), (8, 2)], 20) == [8, 6, 6]
    assert fit_widths([(10, 4), (6, 6), (8, 2)], 12) == [4, 6, 2]  # the least of each; it scrolls
    assert fit_widths([], 5) == []


def test_columns_that_may_go_are_left_out_only_where_even_the_least_widths_do_not_fit():
    columns = [(20, 10), (16, 14), (13, 6), (8, 4)]  # the start screen's sessions, 2 cells of padding each
    assert fit_columns(columns, 65, 2, (3, 2)) == [20, 16, 13, 8]
    assert fit_columns(columns, 42, 2, (3, 2)) == [10, 14, 6, 4]  # every least fits: nothing goes
    assert fit_columns(columns, 41, 2, (3, 2)) == [11, 16, 8, 0]  # the last column goes first
    assert fit_columns(columns, 36, 2, (3, 2)) == [10, 14, 6, 0]
    assert fit_columns(columns, 35, 2, (3, 2)) == [15, 16, 0, 0]  # then the next; the rest share its room
    assert fit_columns(columns, 20, 2, (3, 2)) == [10, 14, 0, 0]  # what may not go stays; the table scrolls
    assert fit_columns(columns, 34, 2) == [10, 14, 6, 4]  # none may go


def test_a_path_too_long_for_its_line_keeps_its_end():
    assert fit_tail("/a/b/session", 12) == "/a/b/session"
    assert fit_tail("/a/b/session", 11) == "…/b/session"
    assert fit_tail("/a/b/session", 8) == "…session"
    assert fit_tail("/a/宽/x", 5) == "…宽/x"  # a wide character takes two cells
    assert fit_tail("/a/宽/x", 4) == "…/x"  # and does not fit in one
    assert fit_tail("abc", 1) == "…" and fit_tail("abc", 0) == ""


@sync
async def test_a_damaged_session_in_a_deep_directory_still_says_what_is_wrong(tmp_path):
    """The detail line under the sessions gives the path one line, its start cut off, so the
    problem below it stays in view whatever the path's length and after a resize."""
    root = tmp_path.joinpath(*["a-rather-long-directory-name"] * 6, "sessions")
    (make_session(root, "b-bad-description") / "session.json").write_text("{ not json")
    app = make_app(root, tmp_path, review=True)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.sessions)
        table = app.screen.query_one("#review-sessions")
        table.move_cursor(row=[s.name for s in app.screen.sessions].index("b-bad-description"))
        await until(pilot, lambda: "damaged: session.json is damaged (JSONDecodeError)" in screen_text(app))
        assert "…" in screen_text(app) and "name/sessions/b-bad-description" in screen_text(app)
        await pilot.resize_terminal(80, 24)
        await until(pilot, lambda: "damaged: session.json is damaged (JSONDecodeError)" in screen_text(app)
                    and all(len(line) <= 80 for line in screen_text(app).splitlines()))
        assert "name/sessions/b-bad-description" in screen_text(app)


@sync
async def test_resizing_during_a_teaching_episode_keeps_the_episode(root, tmp_path):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"})
    async with app.run_test(size=(120, 40)) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client, 3)
        await pictures_fit(pilot, app.screen)
        for width, height in SHRINK_AND_GROW:
            await pilot.resize_terminal(width, height)
            await step(pilot, client, 2)
            if width >= 80:
                await until(pilot, lambda: isinstance(app.screen, TeachScreen))
                teach_screen = app.screen
                assert tuple(teach_screen.size) == (width, height)
                await pictures_fit(pilot, teach_screen)
                await until(pilot, lambda: f" step {client.step - 1} " in screen_text(app))
                assert_laid_out(teach_screen)
                assert teach_screen.query_one("#views").region.right <= width
            else:
                await until(pilot, lambda: isinstance(app.screen, TooSmallScreen))
                assert f"The terminal is {width}×{height}" in words(screen_text(app))
        saved = client.end_episode()
        assert app.return_code is None and client.alive and {"type": "quit"} not in client.sent
        assert len(client.labels) == 3 + 2 * len(SHRINK_AND_GROW) and saved.exists()


@sync
async def test_resizing_during_playback_keeps_playing(root, tmp_path):
    session = make_session(root, "a-good", rounds=2)
    app = make_app(root, tmp_path, review=session)
    async with app.run_test(size=(120, 40)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.detail is not None)
        review = app.screen
        await pilot.press("3")
        await pilot.press("down", "enter")  # r1 e0, the first episode after the demonstration
        pane = review.query_one(PlaybackPane)
        await until(pilot, lambda: pane.playback is not None)
        await pictures_fit(pilot, review)
        for width, height in SHRINK_AND_GROW:
            await pilot.resize_terminal(width, height)
            if width >= 80:
                await until(pilot, lambda: app.screen is review)
                position = pane.position
                await pilot.press("right")
                await until(pilot, lambda: pane.position == min(position + 1, pane.playback.length - 1))
                await pictures_fit(pilot, review)
                assert tuple(review.size) == (width, height)
                assert_laid_out(review)
                for view in review.query(CameraView):
                    assert view.region.right <= width  # the layout follows the terminal
                assert f"step {pane.position + 1}/{pane.playback.length}" in screen_text(app)
            else:
                await until(pilot, lambda: isinstance(app.screen, TooSmallScreen))
        await pilot.press("space")  # and it still plays
        await until(pilot, lambda: pane.position == pane.playback.length - 1)
        assert app.return_code is None


@sync
async def test_the_review_screens_fit_80x24_after_a_shrink(root, tmp_path):
    session = make_session(root, "a-good", rounds=2)
    app = make_app(root, tmp_path, review=session)
    async with app.run_test(size=(120, 40)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.detail is not None)
        await pilot.resize_terminal(80, 24)
        for key, tab in (("1", "sessions"), ("2", "rounds"), ("3", "episodes"), ("4", "playback")):
            await pilot.press(key)
            await until(pilot, lambda: app.screen.query_one(TabbedContent).active == tab)
            await pilot.pause(0.2)  # and its content laid out
            assert_laid_out(app.screen)
            lines = screen_text(app).splitlines()
            assert len(lines) == 24 and all(len(line) <= 80 for line in lines)
        await pilot.press("1")
        await until(pilot, lambda: "finished" in screen_text(app))  # the state column is in view


# -- item 2: the too-small message -------------------------------------------------------------


@sync
async def test_the_too_small_message_follows_every_resize_and_fits(root, tmp_path):
    app = make_app(root, tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen))
        start = app.screen
        for width, height in [(60, 18), (50, 15), (40, 12), (100, 30), (79, 24), (80, 23), (80, 24),
                              (30, 8), (20, 6), (120, 40)]:
            await pilot.resize_terminal(width, height)
            if width >= 80 and height >= 24:
                await until(pilot, lambda: app.screen is start)
                assert "AIA Studio needs" not in screen_text(app)
                continue
            await until(pilot, lambda: isinstance(app.screen, TooSmallScreen)
                        and f"{width}×{height}" in screen_text(app))
            assert sum(isinstance(s, TooSmallScreen) for s in app.screen_stack) == 1
            text = words(screen_text(app))
            if width >= 40 and height >= 10:
                assert (f"The terminal is {width}×{height}; AIA Studio needs at least 80×24. Enlarge the "
                        "window (or make the font smaller). ctrl+q quits.") in text
            else:
                assert f"{width}×{height} is too small; AIA Studio needs 80×24. ctrl+q quits." in text
            assert_laid_out(app.screen)


@sync
async def test_a_resize_the_terminal_has_outgrown_leaves_every_screen_as_it_is(root, tmp_path):
    # A screen holding Resizes of two sizes once laid itself out at each in turn forever (the app
    # froze at its old picture). Every screen, Textual's default one at the bottom included, is
    # the terminal's size, so a Resize of another size is stale and changes nothing.
    app = make_app(root, tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen))
        app.push_screen(QuitScreen("stay or go"))
        await until(pilot, lambda: isinstance(app.screen, QuitScreen))
        screens = list(app.screen_stack)
        assert len(screens) == 3 and all(isinstance(s, FillsTerminal) for s in screens)
        # One stale size each: two would, without the guard, keep the app busy for good.
        handled: list[Screen] = []
        for screen in screens:
            screen.post_message(events.Resize(Size(60, 18), Size(60, 18)))
            screen.call_later(handled.append, screen)  # runs once the Resize before it is handled
        await until(pilot, lambda: len(handled) == len(screens))
        assert [s.outer_size for s in screens] == [Size(100, 30)] * 3
        await pilot.resize_terminal(120, 40)  # and a Resize of the terminal's own size is followed
        await until(pilot, lambda: app.screen.outer_size == Size(120, 40))
        assert_laid_out(app.screen)


@sync
async def test_the_command_palette_and_its_theme_list_drop_stale_resizes_too(root, tmp_path):
    app = make_app(root, tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen))
        await pilot.press("ctrl+p")
        await until(pilot, lambda: isinstance(app.screen, Palette))
        palettes = [app.screen]
        app.screen.dismiss()
        await until(pilot, lambda: isinstance(app.screen, StartScreen))
        app.search_themes()  # the palette's "Change theme" command
        await until(pilot, lambda: isinstance(app.screen, Palette))
        palettes.append(app.screen)
        handled: list[Screen] = []
        app.screen.post_message(events.Resize(Size(60, 18), Size(60, 18)))
        app.screen.call_later(handled.append, app.screen)
        await until(pilot, lambda: handled)
        assert app.screen.outer_size == Size(100, 30) and palettes[0] is not palettes[1]
        await pilot.resize_terminal(120, 40)
        await until(pilot, lambda: app.screen.outer_size == Size(120, 40))


def test_every_screen_of_the_app_drops_stale_resizes():
    modules = [importlib.import_module(f"aia_tui.components.{m.name}")
               for m in pkgutil.iter_modules(components.__path__)]
    screens = {c for m in modules for _, c in inspect.getmembers(m, inspect.isclass)
               if issubclass(c, Screen) and c.__module__.startswith("aia_tui")}
    assert {c.__name__ for c in screens} >= {"StartScreen", "TeachScreen", "ReviewScreen", "TooSmallScreen"}
    assert [c.__name__ for c in screens if not issubclass(c, FillsTerminal)] == []
    assert isinstance(AiaApp().get_default_screen(), FillsTerminal)


# -- item 3: pasting into a number field -------------------------------------------------------


def test_a_count_is_checked_by_its_length_before_it_is_read():
    assert count_in_range("50", 50) == 50 and count_in_range("1", 50) == 1
    for text in ("51", "0", "07", "", " 5", "5 ", "+5", "-1", "1e3", "٣", "²", "5_0", "9" * 3000 + "abc"):
        assert count_in_range(text, 50) is None, text
    assert count_in_range("500", MAX_EPISODES_PER_ROUND) == 500


@sync
async def test_pasting_into_a_number_field_refuses_what_is_not_a_count(root, tmp_path):
    app = make_app(root, tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        rounds = app.screen.query_one("#rounds", CountField)
        episodes = app.screen.query_one("#episodes_per_round", CountField)
        rounds.focus()
        await pilot.pause()
        await pilot.press("end")  # focus selects the text; the pastes go after it
        with hang_guard():
            for pasted in ("9" * 3000 + "abc", "1" * 24 + "a", "1" * 28 + "a", "abc", "\x1b[31m", "٣"):
                rounds.post_message(events.Paste(pasted))
                await pilot.pause()
                assert rounds.value == "3", pasted
            await pilot.press("a", "-", "0")  # typed: "3a", "3-", "30" is fine
            await until(pilot, lambda: rounds.value == "30")
            await pilot.press("1")  # 301 > MAX_ROUNDS
            await pilot.pause()
            assert rounds.value == "30"
            for pasted, expected in (("0", "0"), ("00", ""), (str(MAX_ROUNDS + 1), ""), (str(MAX_ROUNDS), str(MAX_ROUNDS))):
                rounds.value = ""  # 0 rounds: pre-training only, as the schema allows
                rounds.post_message(events.Paste(pasted))
                await pilot.pause()
                assert rounds.value == expected, pasted
            episodes.focus()
            episodes.value = ""
            for pasted, expected in ((str(MAX_EPISODES_PER_ROUND + 1), ""), (str(MAX_EPISODES_PER_ROUND), "500")):
                episodes.post_message(events.Paste(pasted))
                await pilot.pause()
                assert episodes.value == expected, pasted
        assert "rounds: a whole number from 0 to 50" in notices(app)  # it says what it takes
        await pilot.press("ctrl+s")
        await until(pilot, lambda: FakeClient.instances)
        assert FakeClient.instances[-1].options["rounds"] == MAX_ROUNDS
        assert FakeClient.instances[-1].options["episodes_per_round"] == MAX_EPISODES_PER_ROUND


@sync
async def test_a_count_out_of_range_from_the_command_line_is_not_started(root, tmp_path):
    app = make_app(root, tmp_path, start={"rounds": 10**30})
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        await pilot.press("ctrl+s")
        await until(pilot, lambda: "rounds: a whole number from 0 to 50" in notices(app))
        assert not FakeClient.instances


# -- item 4: keys that arrive in one read ------------------------------------------------------


async def feed(pilot, app, data: str) -> None:
    """``data`` as one read from the terminal: through Textual's parser and the driver's
    message path, every key queued before the app handles the first."""
    for message in XTermParser().feed(data):
        app._driver.process_message(message)
    await pilot.pause()


@pytest.mark.parametrize(("before", "data", "after"), [
    ("34", "\x7f9", "39"), ("3", "4\x7f", "3"), ("34", "\x7f\x7f12", "12"), ("", "1\x7f2", "2"),
    ("34", "\x1b[D5", "354"), ("34", "\x1b[H\x1b[3~2", "24"), ("", "12\x7f\x7f\x7f7", "7"),
])
@sync
async def test_a_backspace_in_the_same_read_as_a_character_keeps_both(root, tmp_path, before, data, after):
    app = make_app(root, tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        episodes = app.screen.query_one("#episodes_per_round", CountField)  # 1 to 500: room for each case
        episodes.focus()
        await pilot.pause()
        episodes.value = before
        episodes.cursor_position = len(before)
        await pilot.pause()
        assert episodes.selection.is_empty
        await feed(pilot, app, data)
        await until(pilot, lambda: episodes.value == after, timeout=5)
        await pilot.pause(0.2)
        assert episodes.value == after


@sync
async def test_the_export_path_field_keeps_keys_in_order(root, tmp_path):
    session = make_session(root, "a-good", rounds=2)
    app = make_app(root, tmp_path, review=session)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.detail is not None)
        await pilot.press("ctrl+e")
        await until(pilot, lambda: isinstance(app.screen, ExportScreen))
        path = app.screen.query_one("#export-path")
        path.focus()
        await pilot.pause()
        await feed(pilot, app, "ab\x7fc.md")
        await until(pilot, lambda: path.value == "ac.md")


# -- item 5: the exit status and the last word after a crash -----------------------------------


def headless(app: AiaApp, script) -> int:
    """``run_app`` as `aia teach` runs it, headless, with ``script`` playing the operator."""

    async def auto_pilot(pilot):
        try:
            await script(pilot)
        except BaseException:
            app.exit(99)  # a failing script must not leave the app running
            raise

    return run_app(app, headless=True, size=(100, 30), auto_pilot=auto_pilot)


def test_the_engine_dying_exits_non_zero_and_says_how_to_resume(root, tmp_path, capsys):
    session = make_session(root, "live", finished=False, evaluated=1)
    app = make_app(root, tmp_path, session=session, start={"task": "pick_and_lift", "method": "aia"})

    async def script(pilot):
        client = await teach(pilot, app)
        await step(pilot, client, 2)
        client.die(1)
        await until(pilot, lambda: isinstance(app.screen, EngineDiedScreen))
        assert "aia teach --resume" in words(screen_text(app))
        await pilot.press("ctrl+q")
        await until(pilot, lambda: isinstance(app.screen, QuitScreen))
        await pilot.press("y")

    assert headless(app, script) == 1
    err = capsys.readouterr().err
    assert "stopped after the engine did" in err
    assert f"Session {session} keeps everything saved before" in err
    assert f"Carry on with: aia teach --resume {session}" in err


def test_a_crash_of_the_app_exits_non_zero_and_says_how_to_resume(root, tmp_path, capsys, monkeypatch):
    session = make_session(root, "live", finished=False, evaluated=1)

    def broken(self, m):
        raise RuntimeError("a bug in the app")

    monkeypatch.setattr(TeachScreen, "_on_episode_done", broken)
    app = make_app(root, tmp_path, session=session, start={"task": "pick_and_lift", "method": "aia"})

    async def script(pilot):
        client = await teach(pilot, app)
        await step(pilot, client, 2)
        client.end_episode()
        await until(pilot, lambda: app.return_code is not None, timeout=60)  # the crash ends the app

    assert headless(app, script) == 1
    err = capsys.readouterr().err
    assert "because of an error in the app" in err
    assert f"Carry on with: aia teach --resume {session}" in err
    assert FakeClient.instances[-1].alive is False  # the engine was told to stop


def test_a_deliberate_quit_exits_zero_and_says_nothing_more(root, tmp_path, capsys):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"})

    async def script(pilot):
        await teach(pilot, app)
        await pilot.press("ctrl+q", "y")

    assert headless(app, script) == 0
    assert "Carry on" not in capsys.readouterr().err


@sync
async def test_teach_resume_continues_the_session_at_once(root, tmp_path):
    session = make_session(root, "older", finished=False, evaluated=1)
    app = AiaApp(sessions_dir=root, settings_path=tmp_path / "tui.json", catalog_loader=lambda: CATALOG,
                 client_factory=FakeClient.factory(session), resume=session)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: FakeClient.instances and isinstance(app.screen, TeachScreen))
        assert FakeClient.instances[0].resumed and FakeClient.instances[0].session == session


# -- item 9 and 14: `aia review` without a terminal, or on a path that is no session ------------


def aia(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """`aia ARGS` with no terminal: stdin from /dev/null, output to pipes."""
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    return subprocess.run([sys.executable, "-m", "aia_tui.cli", *args], stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=env)


def test_review_without_a_terminal_says_so_and_exits_2(root):
    make_session(root, "a-good")
    for args in (["review", "--sessions-dir", str(root)], ["review", str(root / "a-good")], ["teach"]):
        done = aia(*args)
        assert done.returncode == 2, (args, done.stderr)
        assert "is a terminal app, but its standard input is not a terminal" in done.stderr
        assert "aia sessions" in done.stderr and "Traceback" not in done.stderr


def test_review_of_a_path_that_is_no_session_names_it_and_the_fix(root, tmp_path):
    (tmp_path / "plain-dir").mkdir()
    (tmp_path / "a-file").write_text("x")
    for path, problem in ((tmp_path / "nonexistent", "no such directory"),
                          (tmp_path / "plain-dir", "it is not a session (it has no session.json)"),
                          (tmp_path / "a-file", "it is a file, not a session directory"),
                          (tmp_path / ("x" * 5000), "File name too long")):
        done = aia("review", str(path))
        assert done.returncode == 1, (path, done.stderr)
        message = " ".join(done.stderr.split())
        assert f"cannot review {str(path)[:60]}" in message and problem in message, message
        assert "`aia sessions` lists the sessions" in message and "Traceback" not in done.stderr
    done = aia("review", "--sessions-dir", str(tmp_path / "nonexistent"))
    assert done.returncode == 1 and "does not exist" in done.stderr
    done = aia("teach", "--resume", str(tmp_path / "plain-dir"))
    assert done.returncode == 1 and "cannot resume" in done.stderr and "it is not a session" in done.stderr


def test_teach_counts_have_the_documented_bounds():
    for flag, value in (("--rounds", "51"), ("--episodes-per-round", "501"), ("--workers", "65"),
                        ("--rounds", "9" * 3000)):
        done = aia("teach", flag, value)
        assert done.returncode == 2 and "is not a whole number from" in done.stderr, (flag, done.stderr)


# -- item 13: raw text in the review screen ----------------------------------------------------


@sync
async def test_bidirectional_controls_and_newlines_in_names_are_shown_escaped(root, tmp_path):
    make_session(root, "evil\u202eoops\nline2", spec={"task": "pick\u2066_and\u200b_lift", "teacher": "t\x9bx"})
    app = make_app(root, tmp_path, review=True)
    async with app.run_test(size=(120, 40)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.sessions)
        await until(pilot, lambda: "evil" in screen_text(app))
        table = app.screen.query_one("#review-sessions")
        table.move_cursor(row=[s.name for s in app.screen.sessions].index("evil\u202eoops\nline2"))
        await until(pilot, lambda: "t\\x9bx" in screen_text(app))  # the detail of the highlighted row
        text = screen_text(app)
        assert "evil\\u202eoops\\nline" in text and "pick\\u2066_an" in text  # in their columns' widths
        await pilot.press("enter")
        await until(pilot, lambda: app.screen.detail is not None
                    and app.screen.query_one(TabbedContent).active == "rounds")
        await pilot.pause(0.2)
        title = screen_text(app).splitlines()[0]
        assert "review · evil\\u202eoops\\nline2 · pick\\u2066_and\\u200b_lift · aia · teacher t\\x9bx" in title
        for shown in (screen_text(app), text):
            assert not any(ch in shown for ch in "\u202e\u2066\u200b\x9b"), "a raw control reached the screen"
