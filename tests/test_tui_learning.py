"""What the policy learned, in the review screen: the charts (success with its 95% interval, the
stages per round, the training loss per epoch from the checkpoints' headers) and the evaluation
episodes each round kept, played beside a teaching episode of the same round; hostile kept
episode files and checkpoint headers are refused with a message that names the problem."""

from __future__ import annotations

import json
import os
import pickle
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import save_file
from textual.app import App
from textual.widgets import TabbedContent

from aia_engine.data.episode import Episode, EpisodeFileError, save_episode
from aia_engine.data.journal import Journal
from aia_engine.data.labels import Feedback, Source
from aia_engine.render.svg import log_ticks
from aia_tui.components.learning import LossChart, epoch_ticks, loss_figures, success_figures
from aia_tui.components import review
from aia_tui.components.review import PlaybackPane, ReviewScreen
from aia_tui.sessions import KeptEvaluation, LossCurve, kept_header, kept_steps, load_kept_playback, loss_curves

sys.path.insert(0, str(Path(__file__).parent))
from test_tui import make_app, screen_text, shows, sync, until  # noqa: E402
from tui_fakes import STAGES, FakeClient, gradient, make_session, write_episode  # noqa: E402

LOSSES = {0: [2.0, 0.9, 0.5, 0.2, 0.1], 1: [0.12, 0.08], 2: [0.07, 0.05]}
KEPT_LENGTH, KEPT_EVERY = 9, 2  # steps 0, 2, 4, 6, 8 kept


def write_checkpoint_header(session: Path, round_: int, losses: list[float]) -> None:
    """A safetensors file whose aia header holds a training report, as training writes it."""
    header = {"format": 1, "info": {"round": round_, "report": {"epochs": len(losses), "train_loss": losses}}}
    save_file({"w": np.zeros(2, np.float32)}, str(session / "checkpoints" / f"round_{round_:02d}.safetensors"),
              metadata={"aia_checkpoint": json.dumps(header)})


def kept_episode(round_: int, index: int, length: int = KEPT_LENGTH, every: int = KEPT_EVERY) -> Episode:
    steps = kept_steps(length, every)
    n = len(steps)
    return Episode(
        task="pick_and_lift", seed=5000 + 10 * round_ + index,
        frames=np.stack([gradient(128, 128, 7 * t) for t in steps]),
        scene_frames=np.stack([gradient(144, 192, 7 * t) for t in steps]),
        proprio=np.zeros((n, 8), np.float32), actions=np.zeros((n, 8), np.float32),
        source=np.ones(n, np.uint8), feedback=np.zeros(n, np.uint8),
        stages=np.array([[True, t >= 4, t >= 8] for t in steps]), stage_names=STAGES, success=index == 1,
        info={"evaluation": {"index": index, "every": every, "length": length}, "round": round_},
    )


def learned_session(root: Path, name: str = "learned", kept: int = 2) -> Path:
    """tui_fakes' two-round session, with its checkpoints' loss reports and ``kept`` evaluation
    episodes per round, journaled as the loop journals them."""
    session = make_session(root, name, rounds=2)
    for round_, losses in LOSSES.items():
        write_checkpoint_header(session, round_, losses)
    lines = []
    for line in (session / "journal.jsonl").read_text().splitlines():
        event = json.loads(line)
        if event["event"] == "evaluated":
            (session / "evals" / f"round_{event['round']:02d}").mkdir()
            for index in range(kept):
                save_episode(kept_episode(event["round"], index), kept_path(session, event["round"], index))
            event["kept_episodes"] = kept
        lines.append(json.dumps(event))
    (session / "journal.jsonl").write_text("\n".join(lines) + "\n")
    return session


def words(text: str) -> str:
    """Screen text with its line breaks and runs of spaces as single spaces (a long line wraps)."""
    return " ".join(text.split())


def kept_path(session: Path, round_: int, index: int) -> Path:
    return session / "evals" / f"round_{round_:02d}" / f"episode_{index:05d}.npz"


@pytest.fixture
def root(tmp_path) -> Path:
    FakeClient.instances.clear()
    return tmp_path / "sessions"


async def open_review(pilot, app) -> ReviewScreen:
    await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.detail is not None
                and len(app.screen.kept_headers) == len(app.screen.detail.kept))
    return app.screen


# -- the charts ---------------------------------------------------------------------------------


@sync
async def test_the_charts_show_the_figures_of_a_known_session(root, tmp_path):
    session = learned_session(root)
    app = make_app(root, tmp_path, review=session)
    async with app.run_test(size=(180, 56)) as pilot:
        await open_review(pilot, app)
        await pilot.press("5")
        await until(pilot, lambda: app.screen.query_one(TabbedContent).active == "charts")
        text = await shows(pilot, app, "Success per round (bars) with its 95% interval", "epoch (log loss axis)")
        # success per round, with its 95% interval (tui_fakes journals 0.25 * round and rate + 0.3)
        assert "Success per round (bars) with its 95% interval" in text
        assert "pre 0% (95% 0%–30%) · r1 25% (95% 0%–55%) · r2 50% (95% 0%–80%)" in text
        # the stages reached per round, names shown literally (no markup from a file)
        assert "correct trajectory: pre 100% · r1 100% · r2 100%" in text
        assert "grasp [b]block[/b]: pre 30% · r1 55% · r2 80%" in text
        assert "lift: pre 0% · r1 25% · r2 50%" in text
        # the loss per epoch of each round, from the checkpoints' headers, on a log axis (2 to 0.05)
        assert "pre: 5 epochs, 2.0000 → 0.1000 · r1: 2 epochs, 0.1200 → 0.0800 · r2: 2 epochs, 0.0700 → 0.0500" \
            in text
        assert "epoch (log loss axis)" in text
        lines = text.splitlines()
        axis = lines[next(i for i, line in enumerate(lines) if "epoch (log loss axis)" in line) - 1]
        assert axis.split() == ["1", "2", "4", "6", "8", "9"]  # whole epochs, the last among them
        for tick in ("0.05┤", "0.1┤", "0.5┤", "2┤", "100%┤", "50%┤", "0%┤"):
            assert tick in text.replace(" ", ""), tick


def test_chart_figures_and_ticks_are_exact():
    curves = (LossCurve(0, (1.0, None, 0.25)), LossCurve(3, (0.5,)))
    assert loss_figures(curves) == "pre: 3 epochs, 1.0000 → 0.2500 · r3: 1 epoch, 0.5000"
    assert loss_figures(()) == "no training loss recorded yet"
    assert success_figures(()) == "no evaluated rounds yet"
    assert log_ticks([0.05, 2.0]) == [0.05, 0.1, 0.2, 0.5, 1.0, 2.0]
    assert log_ticks([0.001, 20.0]) == [0.001, 0.01, 0.1, 1.0, 10.0, 20.0]
    # Whole epochs, at most six, the last epoch among them.
    assert epoch_ticks(1) == [1] and epoch_ticks(5) == [1, 2, 3, 4, 5]
    assert epoch_ticks(55) == [1, 20, 40, 55]  # 50 is nearer 55 than half a step of 10
    assert epoch_ticks(80) == [1, 20, 40, 60, 80]
    assert epoch_ticks(534) == [1, 100, 200, 300, 400, 534]


class ChartApp(App):
    def compose(self):
        yield LossChart(id="live")


@sync
async def test_the_loss_chart_follows_training_epoch_by_epoch():
    """The teach screen's use: each ``train_progress`` message of the engine adds its epoch."""
    app = ChartApp()
    async with app.run_test(size=(80, 24)) as pilot:
        chart = app.query_one(LossChart)
        chart.show((LossCurve(0, (0.9, 0.4)),))
        for epoch, loss in enumerate((0.5, 0.3, 0.2), start=1):
            chart.add_train_progress({"type": "train_progress", "round": 1, "epoch": epoch, "epochs": 3,
                                      "loss": loss, "val_loss": None})
        chart.add_train_progress({"round": True, "epoch": "2", "loss": 9.0})  # malformed: ignored
        chart.add_train_progress({"round": 1, "epoch": 2, "loss": float("nan")})  # epoch 2 again: replaced
        await until(pilot, lambda: "pre: 2 epochs, 0.9000 → 0.4000 · r1: 2 epochs, 0.5000 → 0.5000" in screen_text(app),
                    app=app)
        assert chart.curves == (LossCurve(0, (0.9, 0.4)), LossCurve(1, (0.5, None)))


# -- kept evaluation episodes --------------------------------------------------------------------


@sync
async def test_review_lists_and_plays_a_kept_evaluation_episode_beside_a_teaching_episode(root, tmp_path, monkeypatch):
    monkeypatch.setattr(review, "PLAY_HZ", 4)  # slow enough that both are still playing when looked at
    session = learned_session(root)
    second = write_episode(session, 1, 1, [(Source.AGENT, Feedback.GOOD)] * 4)  # round 1 taught twice
    Journal(session / "journal.jsonl").append("episode_saved", round=1, index=1, file=str(second.relative_to(session)),
                                              seed=9, success=True, length=4, stages=[1, 1, 1], interventions=0)
    app = make_app(root, tmp_path, review=session)
    async with app.run_test(size=(160, 40)) as pilot:
        screen = await open_review(pilot, app)
        await pilot.press("6")
        await until(pilot, lambda: screen.query_one(TabbedContent).active == "evaluations")
        await shows(pilot, app, "pre    episode 0   5000        no success  9      5",
                    "1      episode 1   5011        success", "2      episode 0   5020",
                    "evals/round_00/episode_00000.npz · enter: play it beside a teaching episode")
        await pilot.press("enter")  # round 0's first: beside demonstration 0, its policy's only data
        evaluation, teaching = screen.query_one("#compare-eval", PlaybackPane), screen.query_one("#compare-teach",
                                                                                                PlaybackPane)
        await until(pilot, lambda: evaluation.playback is not None and teaching.playback is not None)
        text = screen_text(app)
        assert "evaluation · policy of pre-training" in text and "teaching: demo 0" in text
        assert "pre eval 0 · step 1/9 · agent · no success" in text and "demo 0 · step 1/5 · demo" in text
        await pilot.press("right", "right")  # the kept frames are control steps 1, 3, 5, ... (from 1)
        await shows(pilot, app, "pre eval 0 · step 5/9 · agent")
        assert evaluation.position == 2
        assert "stages reached: correct trajectory, grasp [b]block[/b]" in screen_text(app)
        assert np.array_equal(evaluation.playback.frames[2], gradient(128, 128, 7 * 4))
        await pilot.press("end")
        assert "step 9/9" in screen_text(app)
        # round 1's second kept episode: beside round 1's teaching episode
        await pilot.press("6")
        table = screen.query_one("#review-kept")
        table.move_cursor(row=3)
        await pilot.press("enter")
        await until(pilot, lambda: evaluation.label == "r1 eval 1" and teaching.label == "r1 e0")
        await shows(pilot, app, "evaluation · policy of round 1", "teaching: r1 e0",
                    "r1 eval 1 · step 1/9 · agent · success", "r1 e0 · step 1/12 · agent")
        await pilot.press("t")  # the round's next teaching episode, and round again to the first
        await until(pilot, lambda: teaching.label == "r1 e1" and teaching.playback.length == 4)
        assert evaluation.label == "r1 eval 1" and "teaching: r1 e1" in screen_text(app)
        await pilot.press("t")
        await until(pilot, lambda: teaching.label == "r1 e0")
        await pilot.press("p")  # both play together, and pause together
        assert evaluation.playing and teaching.playing
        await until(pilot, lambda: evaluation.position > 0 and teaching.position > 0)
        await pilot.press("p")
        assert not evaluation.playing and not teaching.playing
        assert screen.query_one("#compare-eval #review-wrist").canvas.picture is not None


@sync
async def test_a_session_that_kept_nothing_says_so(root, tmp_path):
    session = make_session(root, "old", rounds=1)
    app = make_app(root, tmp_path, review=session)
    async with app.run_test(size=(100, 30)) as pilot:
        await open_review(pilot, app)
        await pilot.press("6")
        await shows(pilot, app, "no evaluation episodes were kept in this session")
        await pilot.press("enter")
        await pilot.pause(0.3)
        assert app.screen.query_one("#compare-eval", PlaybackPane).playback is None


# -- hostile files -------------------------------------------------------------------------------


class Payload:
    """Unpickling this creates the marker file: proof that code from the file ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _pickled_actions(path: Path, marker: Path) -> None:
    save_episode(kept_episode(1, 0), path)
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["actions"] = np.array([Payload(marker)], dtype=object)
    with open(path, "wb") as f:
        np.savez(f, **arrays)


def _symlink(path: Path, marker: Path) -> None:
    elsewhere = path.parent.parent.parent.parent / "elsewhere.npz"
    save_episode(kept_episode(1, 0), elsewhere)
    path.symlink_to(elsewhere)


def _fifo(path: Path, marker: Path) -> None:
    os.mkfifo(path)


def _endless(path: Path, marker: Path) -> None:
    """An episode whose frames array declares 40,000 steps (a few bytes on disk)."""
    save_episode(kept_episode(1, 0), path)
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    header = np.lib.format.header_data_from_array_1_0(arrays["frames"])
    header["shape"] = (40_000, 128, 128, 3)
    import zipfile

    with zipfile.ZipFile(path, "w") as archive:
        for name, array in arrays.items():
            if name == "frames":
                with archive.open("frames.npy", "w") as member:
                    np.lib.format.write_array_header_1_0(member, header)
            else:
                with archive.open(f"{name}.npy", "w") as member:
                    np.lib.format.write_array(member, array, allow_pickle=False)


def _lying_header(path: Path, marker: Path) -> None:
    """A sound episode file whose evaluation entry claims more steps than it holds frames for."""
    episode = kept_episode(1, 0)
    episode.info["evaluation"]["length"] = 100
    save_episode(episode, path)


def _other_round(path: Path, marker: Path) -> None:
    save_episode(kept_episode(2, 0), path)  # round 2's file put in round 1's place


def _not_an_evaluation(path: Path, marker: Path) -> None:
    episode = kept_episode(1, 0)
    episode.info = {"round": 1}
    save_episode(episode, path)


def _linked_directory(path: Path, marker: Path) -> None:
    """The round's folder is a link to a folder outside the session holding a sound file."""
    outside = path.parent.parent.parent.parent / "outside"
    outside.mkdir()
    save_episode(kept_episode(1, 0), outside / path.name)
    for child in path.parent.iterdir():
        child.unlink()
    path.parent.rmdir()
    path.parent.symlink_to(outside)


HOSTILE = {
    "pickle payload": (_pickled_actions, "actions is an array of objects, which only unpickling reads"),
    "symbolic link": (_symlink, "is a symbolic link, not an episode file"),
    "FIFO": (_fifo, "is a FIFO (named pipe), not an episode file"),
    "40,000 steps declared": (_endless, "frames has shape (40000, 128, 128, 3), expected (at most 300"),
    "header lies about its steps": (_lying_header, "its header says 100 steps kept every 2 (51 frames), but it "
                                                   "holds 5"),
    "another round's file": (_other_round, "its header says round 2 episode 0, but it is kept as round 1 "
                                           "episode 0"),
    "not an evaluation episode": (_not_an_evaluation, "not a kept evaluation episode (its header has no "
                                                      "'evaluation' entry)"),
    "linked round folder": (_linked_directory, "round_01/ is a symbolic link, not a directory of the session: "
                                               "the studio reads no evaluation episode through it"),
}


@pytest.fixture
def marker(tmp_path) -> Path:
    marker = tmp_path / "code-from-the-file-ran"
    yield marker
    assert not marker.exists(), "unpickling ran code from a file"


@pytest.mark.parametrize("kind", HOSTILE)
def test_a_hostile_kept_episode_is_refused_naming_the_problem(root, marker, kind):
    session = learned_session(root, kept=1)
    path = kept_path(session, 1, 0)
    path.unlink()
    craft, expected = HOSTILE[kind]
    craft(path, marker)
    kept = KeptEvaluation(1, 0, path)
    for read in (kept_header, load_kept_playback):
        with pytest.raises(EpisodeFileError) as refused:
            read(kept)
        assert expected in str(refused.value) and str(refused.value).startswith(str(path))


@sync
async def test_the_review_shows_why_a_kept_episode_is_refused_and_plays_nothing(root, tmp_path, marker):
    session = learned_session(root)
    _pickled_actions(kept_path(session, 1, 0), marker)
    kept_path(session, 2, 1).unlink()
    os.mkfifo(kept_path(session, 2, 1))
    app = make_app(root, tmp_path, review=session)
    async with app.run_test(size=(110, 40)) as pilot:
        screen = await open_review(pilot, app)
        await pilot.press("6")
        await pilot.pause(0.2)
        table = screen.query_one("#review-kept")
        table.move_cursor(row=2)
        refused = ("evals/round_01/episode_00000.npz: damaged: damaged or not an episode file (actions is an array "
                   "of objects, which only unpickling reads)")  # in full, however it wraps
        await until(pilot, lambda: "1      episode 0               damaged" in screen_text(app)
                    and refused in words(screen_text(app)), app=app)
        await pilot.press("enter")
        await until(pilot, lambda: any(n.title == "cannot play the episode" for n in app._notifications))
        refusal = next(n for n in app._notifications if n.title == "cannot play the episode")
        assert refusal.message.endswith("episode_00000.npz: damaged or not an episode file (actions is an array of "
                                        "objects, which only unpickling reads)") and refusal.severity == "error"
        assert screen.query_one("#compare-eval", PlaybackPane).playback is None
        table.move_cursor(row=5)
        await shows(pilot, app, "evals/round_02/episode_00001.npz: damaged: is a FIFO (named pipe), not an episode file")
        table.move_cursor(row=4)  # the sound ones still play
        await pilot.press("enter")
        await until(pilot, lambda: screen.query_one("#compare-eval", PlaybackPane).label == "r2 eval 0")


@pytest.mark.parametrize("craft, expected", [
    (lambda f: f.write_bytes(b"\x01"), "round_01.safetensors is too short to be a checkpoint"),
    (lambda f: f.write_bytes(struct.pack("<Q", 1 << 40)), "round_01.safetensors declares a 1099511627776-byte header"),
    (lambda f: f.write_bytes(struct.pack("<Q", 4) + b"[[[["), "round_01.safetensors has no readable training report"),
    (lambda f: f.write_bytes(pickle.dumps({"train_loss": [1.0]})), "round_01.safetensors declares a 496305280-byte"),
    (lambda f: os.mkfifo(f), "round_01.safetensors is a FIFO (named pipe), not a regular file"),
])
def test_a_hostile_checkpoint_header_gives_no_curve_and_says_why(root, craft, expected):
    session = learned_session(root, kept=0)
    file = session / "checkpoints" / "round_01.safetensors"
    file.unlink()
    craft(file)
    curves, problems = loss_curves(session, [0, 1, 2])
    assert [c.round for c in curves] == [0, 2] and expected in problems[1]
