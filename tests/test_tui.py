"""The terminal app: encoders, terminal detection, and the screens driven with App.run_test and
Pilot against a fake engine client (tests/tui_fakes.py); plus a real terminal check in tmux."""

from __future__ import annotations

import asyncio
import base64
import difflib
import functools
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from textual.command import CommandPalette
from textual.containers import ScrollableContainer
from textual.widgets import Footer, Select, TabbedContent
from textual.widgets._select import SelectOverlay

from aia_engine.data.labels import Feedback, Source
from aia_engine.data.session import (
    START_EPISODES_PER_ROUND, START_EVAL_EPISODES, START_PRETRAIN_UPDATES, SessionSpec, spec_fields,
)
from aia_engine.limits import MAX_ROUNDS
from aia_engine.teach.keyboard import KEY_STEP_M
from aia_tui.app import AiaApp, run_review, run_teach
from aia_tui.components.camera import CameraView
from aia_tui.components.dialogs import EngineDiedScreen, QuitScreen, TooSmallScreen
from aia_tui.components.export import ExportScreen
from aia_tui.components.fields import CountField
from aia_tui.components.help import HelpScreen
from aia_tui.components.review import PlaybackPane, ReviewScreen
from aia_tui.components.start import StartScreen
from aia_tui.components.teach import TeachScreen
from aia_tui.components.timeline import ControlTimeline, bucket
from aia_tui.graphics import UnknownGraphicsError, check_mode, encode
from aia_tui.graphics.bench import SCENE_BOX, WRIST_BOX, measure_encoders, terminal_bytes
from aia_tui.graphics.detect import Capabilities, choose_mode, next_mode, parse_replies
from aia_engine.render.halfblock import xterm256
from aia_engine.render.pixels import resample
from aia_tui.graphics.halfblock import HalfBlockEncoder
from aia_tui.graphics.image import fit_cells
from aia_tui.graphics.sixel import adaptive_palette
from aia_tui.sessions import episode_controls, list_sessions
from aia_tui.settings import Settings

sys.path.insert(0, str(Path(__file__).parent))
from tui_fakes import STAGES, FakeClient, fake_catalog, gradient, make_session  # noqa: E402

CATALOG = fake_catalog(
    tasks={"pick_and_lift": ("lift the [red] block", list(STAGES)),
           "push_button": ("press the button", ["correct trajectory", "press"])},
    methods={"aia": "AIA", "bc": "behavioural cloning"},
    profiles={"expert": "quick", "typical": "average"},
)


def sync(test):
    """Runs an async test (Textual's run_test) without an async pytest plugin."""

    @functools.wraps(test)
    def run(*args, **kwargs):
        return asyncio.run(test(*args, **kwargs))

    return run


def screen_text(app) -> str:
    """What the screen shows, as plain text lines (the compositor's view of it)."""
    return "\n".join(strip.text for strip in app.screen._compositor.render_strips())


def assert_laid_out(screen) -> None:
    """No visible widget pokes out of the screen, and no two siblings overlap (what a scrolling
    container holds may reach beyond it: it is scrolled to)."""
    bounds = screen.region
    for widget in screen.walk_children():
        if not widget.display or not widget.region.area or isinstance(widget.parent, Footer):
            continue  # the footer scrolls sideways by design; help and the palette list every key
        if not any(isinstance(a, ScrollableContainer) for a in widget.ancestors):
            assert bounds.contains_region(widget.region), f"{widget} at {widget.region} is outside {bounds}"
        siblings = [w for w in widget.children if w.display and w.region.area and not w.styles.overlay]
        for i, a in enumerate(siblings):
            for b in siblings[i + 1:]:
                assert not a.region.overlaps(b.region), f"{a} {a.region} overlaps {b} {b.region}"


@pytest.fixture
def root(tmp_path) -> Path:
    FakeClient.instances.clear()
    return tmp_path / "sessions"


TRUECOLOR_TERMINAL = {"TERM": "xterm-256color", "COLORTERM": "truecolor"}


def make_app(root: Path, tmp_path: Path, session: Path | None = None, **kwargs) -> AiaApp:
    session = session or make_session(root, "live", finished=False, evaluated=0)
    kwargs.setdefault("environ", TRUECOLOR_TERMINAL)  # the screens never hang on the test's terminal
    return AiaApp(sessions_dir=root, settings_path=tmp_path / "tui.json", catalog_loader=lambda: CATALOG,
                  client_factory=FakeClient.factory(session), **kwargs)


async def until(pilot, condition, timeout: float = 10.0, app=None) -> None:
    """Wait for ``condition`` (a fixed pause before an assertion is too short when the machine
    is loaded); given ``app``, a timeout says what its screen showed."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out waiting for the app" + (
            f"; the screen:\n{screen_text(app)}" if app is not None else "")
        await pilot.pause(0.05)
    await pilot.pause(0.1)  # and let the screen paint what made it true


async def shows(pilot, app, *present: str, absent: tuple[str, ...] = (), footer: str = "^q Quit") -> str:
    """The screen once it shows every ``present`` text and none of ``absent``, its footer drawn
    (a footer repaints after its bindings change, on a loaded machine some frames later; where
    its keys do not all fit, ``footer="^p palette"``, which always does)."""
    def drawn() -> bool:
        text = screen_text(app)
        return footer in text and all(p in text for p in present) and not any(a in text for a in absent)

    await until(pilot, drawn, app=app)
    return screen_text(app)


async def teach(pilot, app) -> FakeClient:
    await until(pilot, lambda: FakeClient.instances and isinstance(app.screen, TeachScreen) and app.screen.client)
    client = FakeClient.instances[-1]
    client.begin_episode()
    return client


async def step(pilot, client: FakeClient, n: int = 1) -> None:
    for _ in range(n):
        client.tick()
    await pilot.pause(0.25)  # a poll and a panel refresh


# -- encoders ------------------------------------------------------------------------------------


def test_fit_keeps_the_aspect_ratio():
    assert fit_cells(128, 128, 26, 15) == (26, 13)  # square pixels: a cell is two pixels tall
    assert fit_cells(192, 144, 100, 15) == (40, 15)
    assert fit_cells(128, 128, 0, 10) == (0, 0)


def test_halfblock_cells_carry_the_upper_and_lower_pixel():
    rgb = gradient(64, 48)
    strips = HalfBlockEncoder("truecolor").encode(rgb, 12, 8)
    expected = resample(rgb, 16, 12).astype(int)
    assert len(strips) == 8 and all(s.cell_length == 12 for s in strips)
    for y, strip in enumerate(strips):
        x = 0
        for segment in strip:
            assert set(segment.text) == {"\u2580"}
            for _ in segment.text:
                top = segment.style.color.triplet
                bottom = segment.style.bgcolor.triplet
                assert np.abs(np.array(top) - expected[2 * y, x]).max() <= 4
                assert np.abs(np.array(bottom) - expected[2 * y + 1, x]).max() <= 4
                x += 1


def test_256_colours_pick_the_nearest_cube_or_grey():
    pixels = np.array([[[0, 0, 0], [255, 255, 255], [128, 128, 128], [255, 0, 0], [95, 135, 175]]], np.uint8)
    assert xterm256(pixels).tolist() == [[16, 231, 244, 196, 67]]
    strips = HalfBlockEncoder("256").encode(gradient(32, 32), 8, 4)
    assert all(seg.style.color.number is not None for strip in strips for seg in strip)


def decode_sixel(data: str) -> tuple[np.ndarray, dict[int, tuple[int, int, int]]]:
    """A minimal sixel reader: palette registers per pixel (-1 where nothing was drawn)."""
    assert data.startswith("\x1bP") and data.endswith("\x1b\\")
    body = data[data.index("q") + 1 : -2]
    size = re.match(r'"1;1;(\d+);(\d+)', body)
    width, height = int(size.group(1)), int(size.group(2))
    body = body[size.end():]
    image = np.full((height + 6, width), -1)
    palette, colour, x, band = {}, 0, 0, 0
    for token in re.finditer(r"#(\d+)(?:;2;(\d+);(\d+);(\d+))?|!(\d+)(.)|([?-~])|(\$)|(-)", body):
        if token.group(1) is not None:
            colour = int(token.group(1))
            if token.group(2) is not None:
                palette[colour] = tuple(int(token.group(i)) for i in (2, 3, 4))
            continue
        if token.group(8):
            x = 0
            continue
        if token.group(9):
            x, band = 0, band + 1
            continue
        count, char = (int(token.group(5)), token.group(6)) if token.group(5) else (1, token.group(7))
        bits = ord(char) - 63
        for _ in range(count):
            for k in range(6):
                if bits & (1 << k):
                    image[band * 6 + k, x] = colour
            x += 1
    return image[:height], palette


def test_sixel_draws_every_pixel_in_its_palette_colour():
    rgb = gradient(40, 30)
    picture = encode(rgb, "sixel", 6, 4, cell_px=(5, 10))
    drawn, palette = decode_sixel(picture.escape)
    expected_palette, expected = adaptive_palette(resample(rgb, 40, 30))
    assert drawn.shape == expected.shape == (40, 30)
    assert (drawn == expected).all()
    assert palette == {i: tuple(colour) for i, colour in enumerate(expected_palette.tolist())}


def test_kitty_sends_the_frame_compressed_in_chunks():
    rgb = np.random.default_rng(1).integers(0, 256, (128, 128, 3), dtype=np.uint8)
    picture = encode(rgb, "kitty", 26, 13)
    chunks = re.findall(r"\x1b_G([^;]*);([^\x1b]*)\x1b\\", picture.escape)
    assert len(chunks) > 1 and all(len(payload) <= 4096 for _, payload in chunks)
    first = dict(kv.split("=") for kv in chunks[0][0].split(","))
    assert (first["a"], first["f"], first["o"], first["s"], first["v"], first["c"], first["r"]) == \
        ("T", "24", "z", "128", "128", "26", "13")
    assert [c[0].endswith("m=1") for c in chunks] == [True] * (len(chunks) - 1) + [False]
    raw = zlib.decompress(base64.standard_b64decode("".join(p for _, p in chunks)))
    assert np.array_equal(np.frombuffer(raw, np.uint8).reshape(128, 128, 3), rgb)


def test_terminal_replies_decide_the_graphics_mode():
    kitty_and_sixel = parse_replies(b"\x1b_Gi=31;OK\x1b\\\x1b[6;20;9t\x1b[?62;4;22c")
    assert (kitty_and_sixel.kitty, kitty_and_sixel.sixel, kitty_and_sixel.cell_px) == (True, True, (9, 20))
    plain_vt = parse_replies(b"\x1b[?1;2c")
    assert (plain_vt.kitty, plain_vt.sixel) == (False, False)
    assert choose_mode("auto", kitty_and_sixel) == "kitty"
    assert choose_mode("auto", Capabilities(sixel=True)) == "sixel"
    assert choose_mode("auto", plain_vt) == "halfblock"
    assert choose_mode("sixel", plain_vt) == "sixel"  # asked for explicitly: the operator knows best
    assert [next_mode(m, kitty_and_sixel) for m in ("kitty", "sixel", "halfblock")] == ["sixel", "halfblock", "kitty"]


def test_unknown_graphics_mode_lists_the_valid_ones(capsys):
    with pytest.raises(UnknownGraphicsError, match="auto, halfblock, sixel, kitty"):
        check_mode("ascii")
    assert run_teach(graphics="ascii") == 2
    assert "valid modes: auto, halfblock, sixel, kitty" in capsys.readouterr().err


def test_encoders_meet_the_goal_and_report_bytes_per_mode():
    figures = measure_encoders(frames=200)
    assert figures["halfblock_wrist_within_goal"], figures["modes"]["halfblock"]
    for mode in ("halfblock", "halfblock-256", "sixel", "kitty"):
        assert figures["modes"][mode]["bytes_per_teach_frame"] > 0
    assert figures["modes"]["halfblock"]["wrist"]["cells"] == [26, 13]


def test_terminal_bytes_count_escape_codes():
    picture = encode(np.zeros((4, 4, 3), np.uint8), "halfblock", 4, 2)
    assert terminal_bytes(picture, "truecolor") > len("\u2580".encode()) * 8


# -- start and teach -----------------------------------------------------------------------------


@sync
async def test_start_screen_starts_a_session_with_the_form(root, tmp_path):
    make_session(root, "older", finished=False, evaluated=1)
    app = make_app(root, tmp_path, engine_options={"demos": 3})
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        await shows(pilot, app, "New session", "Sessions", "lift the [red] block", "correct trajectory → grasp",
                    "unfinished 1/2", "Start (ctrl+s)")
        assert_laid_out(app.screen)
        assert not app.screen.query_one("#colour-hint").display  # truecolor: no hint, not even a blank line
        app.screen.query_one("#rounds").value = "4"
        await pilot.press("ctrl+s")
        await until(pilot, lambda: FakeClient.instances)
        assert FakeClient.instances[-1].options == {
            "demos": 3, "sessions_dir": str(root), "task": "pick_and_lift", "method": "aia",
            "teacher": "keyboard", "rounds": 4, "episodes_per_round": START_EPISODES_PER_ROUND, "seed": 0,
            "eval_episodes": START_EVAL_EPISODES, "workers": 2, "pretrain_updates": START_PRETRAIN_UPDATES,
            "finetune_epochs": 15}
        assert isinstance(app.screen, TeachScreen)


@sync
async def test_task_and_method_lists_open_on_the_catalogs_choices(root, tmp_path):
    app = make_app(root, tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        for select, names in (("#task", CATALOG.tasks), ("#method", CATALOG.methods)):
            widget = app.screen.query_one(select, Select)
            assert not widget.disabled and widget.value == next(iter(names))
            widget.focus()
            await pilot.press("enter")
            await until(pilot, lambda: widget.query_one(SelectOverlay).option_count == len(names))
            overlay = widget.query_one(SelectOverlay)
            shown = [str(overlay.get_option_at_index(i).prompt) for i in range(overlay.option_count)]
            assert shown == list(names)  # no greyed "loading…" (or blank) entry above them
            assert "loading" not in screen_text(app)
            await pilot.press("escape")


@sync
async def test_every_session_setting_is_on_the_start_screen_with_the_schemas_range(root, tmp_path):
    app = make_app(root, tmp_path, start={"demos": 4})
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        screen = app.screen
        fields = {s.name: screen.query_one(f"#{s.name}", CountField) for s in CATALOG.settings}
        assert set(fields) == {f.name for f in spec_fields() if "range" in f.metadata}
        for f in spec_fields():
            if f.name in fields:
                assert (fields[f.name].low, fields[f.name].high) == f.metadata["range"], f.name
        assert fields["initial_demos"].value == "4"  # `aia teach --demos 4`
        # the start screen's own defaults where the protocol's would keep the operator waiting
        assert fields["pretrain_updates"].value == str(START_PRETRAIN_UPDATES) != str(SessionSpec.pretrain_updates)
        assert fields["eval_episodes"].value == str(START_EVAL_EPISODES) != str(SessionSpec.eval_episodes)
        assert fields["seed"].value == "0" and fields["seed"].count == 0  # a seed may be 0
        assert fields["rounds"].accepts("0") and not fields["episodes_per_round"].accepts("0")
        assert not fields["rounds"].accepts(str(MAX_ROUNDS + 1))
        assert "--demos" in str(fields["initial_demos"].tooltip)  # which option sets it
        fields["eval_episodes"].value = "7"
        fields["pretrain_updates"].value = "60"
        fields["seed"].value = "12"
        screen.query_one("#cameras", Select).value = "wrist"
        await pilot.press("ctrl+s")
        await until(pilot, lambda: FakeClient.instances)
        options = FakeClient.instances[-1].options
    assert options == {"task": "pick_and_lift", "method": "aia", "teacher": "keyboard", "sessions_dir": str(root),
                       "rounds": 3, "episodes_per_round": START_EPISODES_PER_ROUND, "demos": 4, "seed": 12,
                       "eval_episodes": 7,
                       "workers": 2, "pretrain_updates": 60, "finetune_epochs": 15, "no_scene_camera": True}


@sync
async def test_start_screen_resumes_and_opens_review(root, tmp_path):
    older = make_session(root, "older", finished=False, evaluated=1)
    app = make_app(root, tmp_path, session=older)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.sessions)
        table = app.screen.query_one("#sessions")
        table.focus()
        table.move_cursor(row=[s.name for s in app.screen.sessions].index("older"))
        await pilot.press("e")
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.detail is not None)
        assert app.screen.detail.summary.name == "older"
        await pilot.press("escape")
        await until(pilot, lambda: isinstance(app.screen, StartScreen))
        await pilot.press("r")
        await until(pilot, lambda: FakeClient.instances and isinstance(app.screen, TeachScreen))
        assert FakeClient.instances[0].resumed and FakeClient.instances[0].session == older


@sync
async def test_start_screen_at_80_columns_leaves_out_task_and_method_and_names_them_below(root, tmp_path):
    make_session(root, "older", finished=False, evaluated=1)
    app = make_app(root, tmp_path, environ={"TERM": "xterm-256color"})  # the colour hint's five lines, too
    async with app.run_test(size=(80, 24)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None
                    and app.screen.sessions)
        table = app.screen.query_one("#sessions")
        table.focus()
        table.move_cursor(row=[s.name for s in app.screen.sessions].index("older"))
        text = await shows(pilot, app, "older", "pick_and_lift · aia · unfinished", "Start (ctrl+s)",
                           "256 colours guessed", footer="^p palette")  # the hint first among the notes
        assert [str(c.label) for c in table.columns.values()] == ["session", "state"]
        assert table.virtual_size.width <= table.size.width  # nothing to scroll sideways to
        assert "unfinished 1/2" in text.splitlines()[3 + [s.name for s in app.screen.sessions].index("older")]
        assert_laid_out(app.screen)
        await pilot.resize_terminal(120, 30)
        await until(pilot, lambda: len(table.columns) == 4)
        assert [str(c.label) for c in table.columns.values()] == ["session", "state", "task", "method"]
        assert table.virtual_size.width <= table.size.width
        assert_laid_out(app.screen)


@sync
async def test_start_screen_without_sessions_says_where_they_will_be(root, tmp_path):
    root = tmp_path / ("a-long-folder-name-" * 4) / "sessions"  # longer than the summary's line
    app = make_app(root, tmp_path, session=tmp_path / "elsewhere")  # nothing in root
    async with app.run_test(size=(80, 24)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        text = await shows(pilot, app, "none yet", "No sessions yet: ctrl+s starts", "-folder-name-/sessions",
                           footer="^p palette")  # the folder's end, which names it
        assert "…" in text
        assert_laid_out(app.screen)
        # Wider, the line shows more of the folder: it is fitted again at each size.
        def shown_folder() -> str:
            return next(w for w in screen_text(app).split() if w.endswith("-folder-name-/sessions"))
        narrow = shown_folder()
        await pilot.resize_terminal(120, 30)
        await until(pilot, lambda: len(shown_folder()) > len(narrow), app=app)
        assert_laid_out(app.screen)


@sync
async def test_a_start_that_fails_says_why_in_view_on_a_short_terminal(root, tmp_path):
    app = make_app(root, tmp_path, environ={"TERM": "xterm-256color"})
    working = app.client_factory

    class FailingOnce:
        tries = 0

        @classmethod
        def start_new(cls, **options):
            cls.tries += 1
            if cls.tries == 1:
                raise RuntimeError("the engine needs python3.11: install it, or set AIA_PYTHON")
            return working.start_new(**options)

    app.client_factory = FailingOnce
    async with app.run_test(size=(80, 24)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        await pilot.press("ctrl+s")
        await shows(pilot, app, "Did not start", "python3.11: install it, or set", "Start (ctrl+s)",
                    footer="^p palette")  # above the task's notes, whole
        assert isinstance(app.screen, StartScreen) and app.failed
        start = app.screen
        await pilot.press("ctrl+s")  # the next start clears it
        await until(pilot, lambda: isinstance(app.screen, TeachScreen) and FakeClient.instances)
        assert not start.query_one("#start-problem").display


@sync
async def test_take_over_move_release_is_what_the_episode_records(root, tmp_path):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia", "teacher": "keyboard"})
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client, 2)
        await pilot.press("w")  # the agent is in control: no motion may be sent
        assert not [m for m in client.sent if m["type"] == "move"]
        await pilot.press("space")
        await step(pilot, client)  # in control, no key: idle
        await pilot.press("w")
        await step(pilot, client)  # a motion key: a correction
        await pilot.press("r", "q")
        await step(pilot, client)
        await pilot.press("space")
        await step(pilot, client)
        await pilot.press("b")
        await step(pilot, client)
        assert [m["type"] for m in client.sent] == ["take_over", "move", "move", "move", "release", "bad"]
        moves = [m for m in client.sent if m["type"] == "move"]
        assert moves[0]["dpos"] == [KEY_STEP_M, 0.0, 0.0] and moves[1]["dpos"] == [0.0, 0.0, KEY_STEP_M]
        assert moves[2]["dyaw"] > 0 and all(m["gripper"] == 1.0 for m in moves)
        kinds = ["agent", "agent", "idle", "operator", "operator", "agent", "bad"]
        assert app.screen.query_one(ControlTimeline).kinds == kinds
        saved = client.end_episode()
        await shows(pilot, app, "episode 1 saved")
        assert episode_controls(saved) == kinds
        client.emit(type="finished", session=str(client.session), complete=True, reason="finished")
        client.alive = False  # a finished engine exits: that is no error
        await shows(pilot, app, "session finished")
        assert not isinstance(app.screen, EngineDiedScreen)
        await pilot.press("o")
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.detail is not None)
        assert "r1 e0" in str(app.screen.query_one("#review-episodes").get_row_at(1)[0])
        assert client.labels[2:5] == [(Source.TEACHER, Feedback.IDLE), (Source.TEACHER, Feedback.CORRECTION),
                                      (Source.TEACHER, Feedback.CORRECTION)]


@sync
async def test_gripper_pause_slow_motion_and_abort_keys(root, tmp_path):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"})
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client)
        await pilot.press("space")
        await step(pilot, client)
        await pilot.press("g")
        await pilot.press("d")
        await pilot.press("p", "m", "m", "left_square_bracket", "x")
        sent = client.sent
        assert sent[1] == {"type": "move", "dpos": [0.0, 0.0, 0.0], "dyaw": 0.0, "gripper": -1.0}
        assert sent[2]["dpos"] == [0.0, -KEY_STEP_M, 0.0] and sent[2]["gripper"] == -1.0  # stays closed
        assert sent[3:] == [{"type": "pause", "on": True}, {"type": "speed", "factor": 0.25},
                            {"type": "speed", "factor": 1.0}, {"type": "speed", "factor": 0.5},
                            {"type": "abort"}]
        assert "gripper: closed" in screen_text(app)


@sync
async def test_a_scripted_teacher_session_only_watches(root, tmp_path):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia", "teacher": "typical"})
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client, 2)
        await pilot.press("space", "w", "b", "p")
        assert client.sent == [{"type": "pause", "on": True}]
        assert "scripted teacher: watch" in screen_text(app) and "teacher scripted typical" in screen_text(app)


@pytest.mark.parametrize("size", [(100, 30), (80, 24)])
@sync
async def test_teach_screen_shows_everything_at_its_sizes(root, tmp_path, size):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"})
    async with app.run_test(size=size) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client, 4)
        text = await shows(pilot, app, "wrist", "scene", "AGENT in control", "space take over",
                           "round 1/2 · episode 1/2", "step 3", "correct trajectory", "grasp [b]block[/b]",
                           "N_pos 4", "α 1.20", "█ agent", "space Take over")
        assert "\x1b" not in text
        assert_laid_out(app.screen)
        wrist = app.screen.query_one("#wrist", CameraView).canvas
        assert wrist.picture is not None and wrist.picture.cols > 10
        if size == (100, 30):
            assert tuple(wrist.size) == WRIST_BOX
            assert tuple(app.screen.query_one("#scene", CameraView).canvas.size) == SCENE_BOX
        assert_snapshot(app, f"teach-{size[0]}x{size[1]}")


@sync
async def test_retraining_then_evaluation_then_the_scoreboard(root, tmp_path):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"})
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        client.emit(type="status", phase="training", round=1, total=15, paused=False, speed=1.0)
        client.emit(type="train_progress", round=1, epoch=3, epochs=15, loss=0.12345, val_loss=None)
        await shows(pilot, app, "epoch 3/15", "loss 0.1235")
        client.emit(type="status", phase="evaluating", round=1, total=4, paused=False, speed=1.0)
        client.emit(type="eval_progress", round=1, done=2, total=4)
        await shows(pilot, app, "2/4 episodes")
        client.emit(type="round_done", round=1, record={"round": 1, "success_rate": 0.5, "stage_rates": [1.0, 0.75, 0.5]})
        await shows(pilot, app, "R1", "75%", "round 1 evaluated: success 50%")


@sync
async def test_a_dead_engine_is_reported_and_the_session_resumes(root, tmp_path):
    session = make_session(root, "live", finished=False, evaluated=1)
    app = make_app(root, tmp_path, session=session, start={"task": "pick_and_lift", "method": "aia"})
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client, 3)
        saved = client.end_episode()
        journal = (session / "journal.jsonl").read_bytes()
        client.begin_episode(1, 1)
        await step(pilot, client, 2)
        client.die(1)
        await until(pilot, lambda: isinstance(app.screen, EngineDiedScreen))
        text = screen_text(app)
        assert "The engine stopped" in text and "exited with status 1" in text
        assert "boom [red]x[/red]" in text  # its last words, shown literally
        assert "Resume (r)" in text
        await pilot.press("r")
        await until(pilot, lambda: len(FakeClient.instances) == 2 and app.screen.client is FakeClient.instances[1])
        assert FakeClient.instances[1].resumed and FakeClient.instances[1].session == session
        assert saved.exists() and (session / "journal.jsonl").read_bytes() == journal
        await until(pilot, lambda: re.search(r"R0\s+R1", screen_text(app)),  # the rounds already evaluated,
                    app=app)  # read from disk


@sync
async def test_engine_that_fails_to_start_is_reported(root, tmp_path):
    class Broken:
        @staticmethod
        def start_new(**options):
            raise RuntimeError("the engine exited with status 2; it said: unknown task 'x'")

    app = AiaApp(sessions_dir=root, settings_path=tmp_path / "tui.json", catalog_loader=lambda: CATALOG,
                 client_factory=Broken, start={"task": "x", "method": "aia"})
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        await shows(pilot, app, "unknown task 'x'")


@sync
async def test_display_ends_on_the_newest_frame_of_a_20_hz_engine(root, tmp_path):
    """Frames are latest-wins: however far painting falls behind on a loaded machine, the view
    ends on the newest frame, never on a backlog. (The frame rate itself is a benchmark:
    tests/tmux_check.sh, docs/results/README.md.)"""
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"})
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        canvas = app.screen.query_one("#wrist", CameraView).canvas
        started = time.monotonic()

        def paints() -> int:
            return sum(t > started for t in tuple(canvas._painted_at))  # a copy: the app appends to it

        # Three seconds of frames, and on until it has painted twice while they come (not only
        # at the end); however slow painting is, the frames keep coming faster than it.
        feed = client.run_at(20, 3.0, until=lambda: paints() >= 2)
        await until(pilot, lambda: not feed.is_alive(), timeout=150.0)
        assert paints() >= 2, "it painted at most once while the frames came"
        newest = gradient(128, 128, client.step - 1)
        await until(pilot, lambda: canvas._source is not None and np.array_equal(canvas._source[0], newest)
                    and canvas.picture is not None, timeout=30.0)


# -- keys everywhere -----------------------------------------------------------------------------


@sync
async def test_help_screen_and_command_palette_list_the_keys(root, tmp_path):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"})
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client)
        await pilot.press("f1")
        assert isinstance(app.screen, HelpScreen)
        assert "space  Take over from the agent" in screen_text(app)
        text = str(app.screen.query_one("#help-keys").content)  # the whole list, scrolled or not
        for expected in ("space  Take over from the agent", "w / ↑  Move forward (+x)", "q  Rotate the hand left",
                         "+ / 1  Mark what the agent does as good", "[  Slower", "^q  Quit (asks first)",
                         "v  Switch the camera graphics"):
            assert expected in text, expected
        await pilot.press("escape")
        assert isinstance(app.screen, TeachScreen)
        await pilot.press("ctrl+p")
        await until(pilot, lambda: isinstance(app.screen, CommandPalette))
        await pilot.press(*"pause / resume")
        await until(pilot, lambda: "key: p" in screen_text(app), app=app)
        await pilot.press("enter")
        await until(pilot, lambda: client.sent)
        assert client.sent == [{"type": "pause", "on": True}]


@sync
async def test_quit_asks_first_and_stops_the_engine(root, tmp_path):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"})
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        await pilot.press("ctrl+q")
        assert isinstance(app.screen, QuitScreen)
        await pilot.press("n")
        assert isinstance(app.screen, TeachScreen)
        await pilot.press("ctrl+q", "y")
        await pilot.pause(0.1)
    assert client.sent[-1] == {"type": "quit"}
    assert app.return_code == 0


@sync
async def test_a_terminal_that_hangs_up_stops_the_engine_without_asking(root, tmp_path):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"})
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        app.hang_up()
        app.hang_up()  # SIGHUP and the dead terminal both seen: the engine is told once
        await pilot.pause(0.1)
    assert client.sent == [{"type": "quit"}]
    assert app.return_value == 129 and app.terminal_gone


@sync
async def test_a_small_terminal_says_so(root, tmp_path):
    app = make_app(root, tmp_path)
    async with app.run_test(size=(70, 20)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, TooSmallScreen)
                    and "The terminal is 70×20; AIA Studio needs at least 80×24" in screen_text(app))


@sync
async def test_graphics_key_switches_modes(root, tmp_path):
    app = make_app(root, tmp_path, start={"task": "pick_and_lift", "method": "aia"},
                   capabilities=Capabilities(sixel=True, kitty=True, cell_px=(8, 16)))
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client)
        canvas = app.screen.query_one("#wrist", CameraView).canvas
        await until(pilot, lambda: canvas.picture is not None)
        assert canvas.picture.mode == "kitty" and canvas.picture.escape.startswith("\x1b_G")
        await pilot.press("v")
        await until(pilot, lambda: canvas.picture.mode == "sixel")
        assert canvas.picture.escape.startswith("\x1bP")
        await pilot.press("v")
        await until(pilot, lambda: canvas.picture.mode == "halfblock")
        assert canvas.picture.strips


# -- review and export ---------------------------------------------------------------------------


@sync
async def test_review_lists_sessions_even_with_damaged_ones(root, tmp_path):
    make_session(root, "a-good", rounds=2)
    broken = make_session(root, "b-bad-description")
    (broken / "session.json").write_text("{ not json")
    torn = make_session(root, "c-bad-journal")
    lines = (torn / "journal.jsonl").read_text().splitlines()
    lines[3] = "garbage"
    (torn / "journal.jsonl").write_text("\n".join(lines) + "\n")
    summaries = {s.name: s for s in list_sessions(root)}
    assert summaries["b-bad-description"].problem == "session.json is damaged (JSONDecodeError)"
    assert "line 4 is not valid JSON" in summaries["c-bad-journal"].problem
    assert summaries["a-good"].problem is None and summaries["a-good"].best_success == 0.5
    app = make_app(root, tmp_path, review=True)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.sessions)
        await shows(pilot, app, "damaged: session.json", "damaged: journal.jsonl", "a-good", "finished")
        assert_laid_out(app.screen)
        table = app.screen.query_one("#review-sessions")
        table.move_cursor(row=[s.name for s in app.screen.sessions].index("c-bad-journal"))
        await shows(pilot, app, "damaged: journal.jsonl: line 4 is not valid JSON; run `aia doctor`")
        table.move_cursor(row=[s.name for s in app.screen.sessions].index("b-bad-description"))
        await pilot.press("enter")
        await shows(pilot, app, "damaged: session.json is damaged (JSONDecodeError)")
        assert app.screen.detail is None  # nothing opened; the list still works
        table.move_cursor(row=[s.name for s in app.screen.sessions].index("a-good"))
        await pilot.press("enter")
        await until(pilot, lambda: app.screen.detail is not None)
        await shows(pilot, app, "Success per round", "pre", "50%", "Stage success over rounds",
                    "grasp [b]block[/b]", "▃▅▇", "0.50")
        await pilot.press("3")
        await shows(pilot, app, "demo 0", "r1 e0", "r2 e0")
        await pilot.press("down", "enter")
        await until(pilot, lambda: app.screen.query_one(PlaybackPane).playback is not None)
        await shows(pilot, app, "r1 e0 · step 1/12 · agent", footer="^p palette")
        pane = app.screen.query_one(PlaybackPane)
        await pilot.press("right", "right", "right")
        assert pane.position == 3 and "step 4/12 · bad" in screen_text(app)
        await pilot.press("end")
        assert pane.position == 11
        await pilot.press("home")
        assert pane.position == 0
        await until(pilot, lambda: pane.query_one("#review-wrist", CameraView).canvas.picture is not None)
        assert_laid_out(app.screen)


@sync
async def test_export_dialog_writes_the_summary(root, tmp_path):
    session = make_session(root, "a-good", rounds=2)
    app = make_app(root, tmp_path, review=session)
    async with app.run_test(size=(80, 24)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.detail is not None)
        await pilot.press("ctrl+e")
        assert isinstance(app.screen, ExportScreen)
        assert "Format" in screen_text(app) and "Markdown" in screen_text(app)
        assert_laid_out(app.screen)
        await pilot.press("ctrl+e")
        target = session / "export" / "summary.md"
        await until(pilot, lambda: "written:" in screen_text(app))
        assert target.exists() and "pick_and_lift" in target.read_text()


@sync
async def test_untrusted_names_are_shown_literally(root, tmp_path):
    make_session(root, "[bold]x\x1b[31m", spec={"task": "[red]task[/red]"})
    app = make_app(root, tmp_path, review=True)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.sessions)
        await shows(pilot, app, "[bold]x\\x1b[31m", "[red]task[/r")  # escaped as the CLI shows it
        table = app.screen.query_one("#review-sessions")
        table.move_cursor(row=[s.name for s in app.screen.sessions].index("[bold]x\x1b[31m"))
        await pilot.press("enter")
        await until(pilot, lambda: app.screen.detail is not None)
        assert "review · [bold]x\\x1b[31m · [red]task[/red] · aia" in screen_text(app)


# -- themes --------------------------------------------------------------------------------------


@sync
async def test_themes_come_from_files_and_are_remembered(root, tmp_path):
    app = make_app(root, tmp_path, theme="light")
    assert {"dark", "light", "high-contrast"} <= set(app.available_themes)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.pause(0.1)
        assert app.theme == "light"
        app.theme = "high-contrast"
        await pilot.pause(0.1)
    assert Settings.load(tmp_path / "tui.json").theme == "high-contrast"
    again = make_app(root, tmp_path)
    assert again.theme == "high-contrast"
    assert json.loads((tmp_path / "tui.json").read_text()) == {"theme": "high-contrast", "color": None}


def test_unknown_theme_lists_the_valid_ones(root, capsys):
    assert run_review(theme="neon", sessions_dir=root) == 2
    err = capsys.readouterr().err
    assert "unknown theme 'neon'; valid themes:" in err and "high-contrast" in err and "light" in err


def test_an_install_carries_every_theme_of_the_checkout():
    """A non-editable install has no checkout: pyproject's data-files put themes/ where the app
    looks (INSTALLED_THEMES), so each theme file must be matched by those patterns."""
    import tomllib

    from aia_tui.settings import APP_NAME, CHECKOUT_THEMES, INSTALLED_THEMES

    root = CHECKOUT_THEMES.parent
    data_files = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["data-files"]
    patterns = data_files[f"share/{APP_NAME}/themes"]
    shipped = {p for pattern in patterns for p in root.glob(pattern)}
    assert shipped == set(CHECKOUT_THEMES.glob("*.toml")) and len(shipped) >= 3
    assert INSTALLED_THEMES.parts[-3:] == ("share", APP_NAME, "themes")


def test_timeline_groups_steps_by_what_matters_most():
    assert bucket(["agent", "agent", "bad", "agent"], 2) == ["agent", "bad"]
    assert bucket(["agent", "operator", "idle", "agent"], 2) == ["operator", "idle"]
    assert bucket(["agent"] * 3, 5) == ["agent"] * 3


def test_the_app_never_imports_torch_or_pybullet():
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", "import aia_tui.app"],
                         capture_output=True, text=True, check=True).stderr
    loaded = {line.rsplit("|", 1)[-1].strip() for line in out.splitlines()}
    assert not {m for m in loaded if m.split(".")[0] in ("torch", "pybullet")}


# -- a real terminal -----------------------------------------------------------------------------


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (apt-get install -y tmux)")
def test_review_in_a_real_terminal(tmp_path):
    root = tmp_path / "sessions"
    make_session(root, "tmux-session", rounds=2)
    name = f"aia-test-{time.monotonic_ns()}"
    code = (f"from aia_tui.app import run_review; import sys; "
            f"sys.exit(run_review(sessions_dir={str(root)!r}, graphics='halfblock'))")
    env = f"AIA_SESSIONS_DIR={root} XDG_CONFIG_HOME={tmp_path} TERM=xterm-256color COLORTERM=truecolor"
    # COLUMNS/LINES from pytest's environment would override the pane's real size
    command = f"cd {Path(__file__).parents[1]} && env -u COLUMNS -u LINES {env} {sys.executable} -c \"{code}\"; " \
        "echo EXIT=$?; sleep 5"

    def tmux(*args: str) -> str:
        return subprocess.run(["tmux", *args], capture_output=True, text=True, check=True).stdout

    def wait_for(text: str, timeout: float = 15.0) -> str:
        deadline = time.monotonic() + timeout
        while True:
            pane = tmux("capture-pane", "-p", "-t", name)
            if text in pane:
                return pane
            assert time.monotonic() < deadline, f"{text!r} never appeared:\n{pane}"
            time.sleep(0.2)

    tmux("new-session", "-d", "-s", name, "-x", "100", "-y", "30", command)
    try:
        for text in ("tmux-session", "finished", "^q Quit", "f1 Help"):
            wait_for(text)
        tmux("send-keys", "-t", name, "Enter")
        wait_for("Success per round")
        wait_for("Stage success over rounds")
        tmux("send-keys", "-t", name, "q")
        wait_for("Quit AIA Studio?")
        tmux("send-keys", "-t", name, "y")
        wait_for("EXIT=0")
    finally:
        subprocess.run(["tmux", "kill-session", "-t", name], capture_output=True)


# -- snapshots -----------------------------------------------------------------------------------
# Each screen's text as the terminal shows it, against tests/snapshots/NAME.txt, with the figures
# that depend on the clock (times, dates, frame rates, latencies) masked. A failing snapshot
# prints the difference; after an intended change of layout, rewrite them with
# AIA_UPDATE_SNAPSHOTS=1 and read the diff before committing.

SNAPSHOTS = Path(__file__).parent / "snapshots"
_CLOCK = [
    (re.compile(r"\S*/pytest-of-[^/\s]+/pytest-\d+/[^/\s]+"), "TMP"),  # the test's own directory
    (re.compile(r"/tmp/aia-snap-\w{8}"), "TMP"),
    (re.compile(r"\d{4}-\d{2}-\d{2}( \d{2}:\d{2}(:\d{2})?)?"), "YYYY-MM-DD"),
    (re.compile(r"\b\d{2}-\d{2}(?= )"), "MM-DD"),
    (re.compile(r"\b\d+:\d{2}(:\d{2})?\b"), "H:MM"),
    (re.compile(r"\b\d+(\.\d+)? ?(fps|ms|s)\b"), r"N \2"),
    (re.compile(r"^[━╸╺]+$", re.M), "(tab underline, animated)"),
]


def masked(text: str) -> str:
    for pattern, replacement in _CLOCK:
        text = pattern.sub(replacement, text)
    return "\n".join(line.rstrip() for line in text.splitlines()) + "\n"


def assert_snapshot(app, name: str) -> None:
    text, path = masked(screen_text(app)), SNAPSHOTS / f"{name}.txt"
    if os.environ.get("AIA_UPDATE_SNAPSHOTS") == "1":
        path.parent.mkdir(exist_ok=True)
        path.write_text(text)
    assert path.exists(), f"no snapshot {path}: run with AIA_UPDATE_SNAPSHOTS=1 to write it"
    expected = path.read_text()
    if text != expected:
        diff = "".join(difflib.unified_diff(expected.splitlines(True), text.splitlines(True), "snapshot", "screen"))
        pytest.fail(f"screen differs from {path.name}:\n{diff}")


@sync
async def test_snapshot_of_the_start_screen(root, tmp_path):
    make_session(root, "older", finished=False, evaluated=1)
    app = make_app(root, tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        await pilot.pause(0.3)
        assert_snapshot(app, "start-100x30")


@pytest.fixture
def fixed_length_root():
    """A sessions directory whose path always has the same length (the export dialog shows as
    much of it as fits, so a longer path would show less)."""
    base = Path(tempfile.mkdtemp(prefix="aia-snap-", dir="/tmp"))
    FakeClient.instances.clear()
    yield base / "sessions"
    shutil.rmtree(base, ignore_errors=True)


@sync
async def test_snapshot_of_the_review_and_export_screens(fixed_length_root, tmp_path):
    root = fixed_length_root
    session = make_session(root, "a-good", rounds=2)
    app = make_app(root, tmp_path, review=session)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.detail is not None
                    and app.screen.query_one(TabbedContent).active == "rounds")
        await pilot.pause(0.5)
        assert_snapshot(app, "review-100x30")
        await pilot.press("ctrl+e")
        await until(pilot, lambda: isinstance(app.screen, ExportScreen))
        await pilot.pause(0.2)
        assert_snapshot(app, "export-100x30")
