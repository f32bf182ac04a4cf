"""The teach screen tells the truth: every long phase has a bar that moves, its count and an
ETA; the control panel and the footer follow the phase (nothing offers a take-over when no
episode runs); a mark in the operator's control is refused, not echoed; the loss curve takes
the scene's place while the policy trains; a resumed session shows its last saved frames and
its feedback counts before its first step. Driven with Pilot against the fake engine client."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from textual.widgets import ProgressBar, Select

from aia_tui.app import AiaApp
from aia_tui.cli import main
from aia_tui.colour import Colours, UnknownColourError, hint, resolve
from aia_tui.components.start import StartScreen
from aia_tui.settings import Settings
from aia_tui.components.camera import CameraView
from aia_tui.components.learning import LossChart
from aia_tui.components.progress import eta_text
from aia_tui.components.teach import TeachScreen

sys.path.insert(0, str(Path(__file__).parent))
from test_tui import CATALOG, make_app, screen_text, shows, step, sync, teach, until  # noqa: E402
from tui_fakes import FakeClient, make_session  # noqa: E402

START = {"task": "pick_and_lift", "method": "aia", "teacher": "keyboard"}


@pytest.fixture
def root(tmp_path) -> Path:
    FakeClient.instances.clear()
    return tmp_path / "sessions"


async def attached(pilot, app) -> FakeClient:
    """The fake engine, once the teach screen has it (before any episode)."""
    await until(pilot, lambda: FakeClient.instances and isinstance(app.screen, TeachScreen) and app.screen.client)
    return FakeClient.instances[-1]


def footer_keys(app) -> dict[str, str]:
    """What the footer offers now: action -> description (enabled ones only)."""
    return {a.binding.action: a.binding.description for a in app.screen.active_bindings.values() if a.enabled}


def log(app) -> str:
    return str(app.screen.query_one("#teach-log").content)


def colour_hint(app) -> str:
    return str(app.screen.query_one("#colour-hint").content)


def bar(app) -> tuple[float, float | None]:
    b = app.screen.query_one(ProgressBar)
    return b.progress, b.total


def test_eta_reads_minutes_and_hours_and_nothing_when_unknown():
    assert [eta_text(s) for s in (None, float("nan"), -1, 0, 65.4, 3599.6, 3727)] == [
        "", "", "", "ETA 0:00", "ETA 1:05", "ETA 1:00:00", "ETA 1:02:07"]


@sync
async def test_every_long_phase_moves_its_bar_with_its_count_and_eta(root, tmp_path):
    app = make_app(root, tmp_path, start=START)
    async with app.run_test(size=(100, 30)) as pilot:
        client = await attached(pilot, app)
        for done in (0, 17):
            client.emit(type="status", phase="demos", round=0, total=20, done=done, eta_s=95.0 if done else None)
            await pilot.pause(0.2)
        await shows(pilot, app, "recording demonstrations", "17/20 done · ETA 1:35")
        assert bar(app) == (17, 20)
        client.emit(type="status", phase="training", round=0, total=167, done=0)
        # the name its progress messages then keep, whole in the panel (it was clipped before)
        await shows(pilot, app, "before round 1", "pre-training", "epoch 0/167", absent=("pre-training on the",))
        client.emit(type="train_progress", round=0, epoch=16, epochs=167, loss=0.5, done=16, total=167, eta_s=600.0)
        await shows(pilot, app, "pre-training", "epoch 16/167 · ETA 10:00")
        assert bar(app) == (16, 167)
        client.emit(type="status", phase="evaluating", round=1, total=10, done=3, eta_s=42.0)
        client.emit(type="eval_progress", round=1, done=4, total=10, eta_s=40.0)
        await shows(pilot, app, "4/10 episodes · ETA 0:40")
        assert bar(app) == (4, 10)


@sync
async def test_the_control_panel_and_footer_follow_the_phase(root, tmp_path):
    app = make_app(root, tmp_path, start=START)
    async with app.run_test(size=(100, 30)) as pilot:
        client = await attached(pilot, app)
        client.emit(type="status", phase="training", round=0, total=5, done=1)
        await shows(pilot, app, "NO EPISODE running", "the policy trains", absent=("AGENT in control", "Take over"))
        assert "take_over" not in footer_keys(app) and "bad" not in footer_keys(app)
        await pilot.press("space", "b")
        assert client.sent == []

        client.begin_episode()
        await step(pilot, client)
        # success beside a lower last stage is the metric, and the scoreboard says so
        await shows(pilot, app, "a stage counts once all before it did", "space Take over")
        assert footer_keys(app)["take_over"] == "Take over" and "hand_back" not in footer_keys(app)
        await pilot.press("space")
        await step(pilot, client)
        keys = footer_keys(app)
        assert keys["hand_back"] == "Hand back" and "take_over" not in keys and "gripper" in keys
        await shows(pilot, app, "space Hand back", absent=("space Take over",))
        await pilot.press("space")
        await step(pilot, client)
        assert [m["type"] for m in client.sent] == ["take_over", "release"]

        client.end_episode()
        client.emit(type="status", phase="evaluating", round=1, total=4, done=0)
        await shows(pilot, app, "NO EPISODE running", absent=("Take over",))
        assert "take_over" not in footer_keys(app)
        client.emit(type="finished", session=str(client.session), complete=True, reason="finished")
        client.alive = False
        await shows(pilot, app, "SESSION ENDED", absent=("AGENT in control", "Take over"))


@sync
async def test_a_mark_in_the_operators_control_is_refused_and_a_held_mark_sends_each_repeat(root, tmp_path):
    app = make_app(root, tmp_path, start=START)
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client)
        await pilot.press("b", "b", "b")  # a held key: the press and its repeats, each refreshes the latch
        await step(pilot, client)
        assert [m["type"] for m in client.sent] == ["bad", "bad", "bad"]
        assert "marked" not in log(app)  # the timeline shows what the engine recorded
        await pilot.press("space")
        await step(pilot, client)
        await pilot.press("b", "plus")
        await step(pilot, client)
        assert [m["type"] for m in client.sent] == ["bad", "bad", "bad", "take_over"]
        assert "bad mark not sent" in log(app) and "hand back (space)" in log(app)


@sync
async def test_the_loss_curve_takes_the_scenes_place_while_the_policy_trains(root, tmp_path):
    app = make_app(root, tmp_path, start=START)
    async with app.run_test(size=(100, 30)) as pilot:
        client = await teach(pilot, app)
        await step(pilot, client)
        chart, scene = app.screen.query_one(LossChart), app.screen.query_one("#scene", CameraView)
        assert not chart.display and scene.display
        client.emit(type="status", phase="training", round=1, total=3, done=0)
        for epoch, loss in ((1, 0.9), (2, 0.6), (3, 0.5)):
            client.emit(type="train_progress", round=1, epoch=epoch, epochs=3, loss=loss, done=epoch, total=3)
        await shows(pilot, app, "training loss per epoch", "r1: 3 epochs, 0.9000 → 0.5000")
        assert chart.display and not scene.display and chart.region.area > 0
        assert [c.train_loss for c in chart.curves if c.round == 1] == [(0.9, 0.6, 0.5)]
        client.begin_episode(round_=2)
        await step(pilot, client)
        assert not chart.display and scene.display


@sync
async def test_a_resumed_session_shows_its_last_frames_and_its_counts_before_its_first_step(root, tmp_path):
    session = make_session(root, "paused", finished=False, evaluated=1)
    app = AiaApp(sessions_dir=root, settings_path=tmp_path / "tui.json", catalog_loader=lambda: CATALOG,
                 client_factory=FakeClient.factory(session), resume=session)
    async with app.run_test(size=(100, 30)) as pilot:
        client = await attached(pilot, app)
        # between episodes the engine's statuses carry the session's counts (aia_engine/engine/driver.py)
        client.emit(type="status", phase="teaching", round=2, total=1, done=0,
                    counts={"n_pos": 5, "n_neg": 2, "n_cor": 4, "f_cor": 0.3636}, alpha=0.8)
        for camera in ("wrist", "scene"):
            await until(pilot, lambda: app.screen.query_one(f"#{camera}", CameraView).canvas.picture is not None)
        await shows(pilot, app, "N_pos 5", "N_cor 4", "α 0.80")
        await until(pilot, lambda: "last saved frame (round 1 episode 1)" in log(app))


# -- colours --------------------------------------------------------------------------------------

SSH_256 = {"TERM": "xterm-256color", "SSH_CONNECTION": "10.0.0.2 50000 10.0.0.1 22"}


def test_auto_colours_read_colorterm_and_say_when_256_was_a_guess():
    assert resolve("auto", {"COLORTERM": "truecolor", "TERM": "xterm-256color"}) == Colours("auto", "truecolor", False, False)
    assert resolve("auto", {"COLORTERM": "24bit"}).system == "truecolor"
    assert resolve("auto", {"TERM": "xterm-direct"}).system == "truecolor"
    guessed = resolve("auto", SSH_256)
    assert guessed == Colours("auto", "256", True, True)
    assert "ssh does not forward COLORTERM" in hint(guessed) and "SendEnv COLORTERM" in hint(guessed)
    assert "COLORTERM is not set" in hint(resolve("auto", {"TERM": "xterm-256color"}))
    assert hint(resolve("256", SSH_256)) == "" and hint(resolve("truecolor", SSH_256)) == ""
    with pytest.raises(UnknownColourError, match="valid: auto, truecolor, 256"):
        resolve("16", {})


@sync
async def test_the_start_screen_says_it_guessed_256_and_its_colour_setting_is_applied_and_remembered(root, tmp_path):
    app = make_app(root, tmp_path, environ=SSH_256)
    async with app.run_test(size=(100, 30)) as pilot:
        await until(pilot, lambda: isinstance(app.screen, StartScreen) and app.screen.catalog is not None)
        assert app.console.color_system == "256" and app.graphics_name() == "halfblock 256"
        assert "256 colours guessed: ssh does not forward COLORTERM" in colour_hint(app)
        await shows(pilot, app, "SendEnv COLORTERM")
        app.screen.query_one("#colours", Select).value = "truecolor"
        await pilot.pause(0.2)
        assert app.console.color_system == "truecolor" and app.graphics_name() == "halfblock truecolor"
        assert colour_hint(app) == ""
    assert Settings.load(tmp_path / "tui.json").color == "truecolor"
    again = make_app(root, tmp_path, environ=SSH_256)
    assert again.colours.choice == "truecolor" and again.console.color_system == "truecolor"
    chosen = make_app(root, tmp_path, environ=SSH_256, color="256")  # --color wins over the remembered one
    assert chosen.console.color_system == "256"


def test_a_damaged_colour_setting_falls_back_to_auto(tmp_path):
    (tmp_path / "tui.json").write_text('{"theme": "dark", "color": "ultraviolet"}')
    assert Settings.load(tmp_path / "tui.json") == Settings(theme="dark", color=None)


def test_color_flag_refuses_an_unknown_value(capsys):
    with pytest.raises(SystemExit) as info:
        main(["teach", "--color", "16"])
    assert info.value.code == 2
    assert "argument --color: invalid choice: '16' (choose from 'auto', 'truecolor', '256')" in capsys.readouterr().err
