"""The engine process and its client: streaming in order, keyboard labels, a killed engine,
the private socket, and a client that stays light."""

import os
import signal
import socket
import stat
import subprocess
import sys
import time

import pytest

from aia_engine.data.episode import load_episode
from aia_engine.data.labels import Feedback, Source
from aia_engine.data.session import Session
from aia_engine.engine.transport import EngineSetupError, listen
from aia_engine.protocol import Message
from aia_tui.client import EngineClient, EngineError

pytestmark = pytest.mark.usefixtures("shared_work_cache")  # round 0 once per module

TINY = dict(task="push_button", method="aia", rounds=1, episodes_per_round=1, demos=1,
            eval_episodes=1, workers=1, pretrain_updates=1, finetune_epochs=1)


class Recorder:
    """Pumps a client's messages, keeping all of them and counting the frames that came."""

    def __init__(self, client: EngineClient) -> None:
        self.client = client
        self.messages: list[Message] = []
        self.frames: dict[str, list] = {"wrist": [], "scene": []}

    def until(self, predicate, silence: float = 600.0, window: float | None = None) -> dict:
        """The first message that satisfies ``predicate``.

        The bound is on silence, not on the run: any message or frame restarts it, so a loaded
        machine that runs slowly still passes and only an engine that stops talking fails.
        ``window`` bounds the whole wait, for collecting what arrives in a fixed time.
        """
        end = None if window is None else time.monotonic() + window
        quiet_until = time.monotonic() + silence
        while (end is None or time.monotonic() < end) and time.monotonic() < quiet_until:
            message = self.client.next_message(0.05)
            for camera, frames in self.frames.items():
                frame = self.client.latest_frame(camera)
                if frame is not None:
                    frames.append(frame)
                    quiet_until = time.monotonic() + silence
            if message is None:
                assert self.client.alive or self.client.returncode == 0, self.client.stderr_tail()
                continue
            quiet_until = time.monotonic() + silence
            self.messages.append(message)
            assert message.type != "error", message
            if predicate(message):
                return message
        raise TimeoutError(f"timed out; the engine said:\n{self.client.stderr_tail()}")

    def collect(self, seconds: float) -> list[dict]:
        """Every message that arrives within ``seconds``."""
        start = len(self.messages)
        try:
            self.until(lambda m: False, window=seconds)
        except TimeoutError:
            pass
        return self.messages[start:]

    def status(self, **fields):
        return self.until(
            lambda m: m.type == "status" and all(getattr(m, k) == v for k, v in fields.items())
        )

    def of_type(self, kind: str) -> list[dict]:
        return [m for m in self.messages if m.type == kind]


def test_a_scripted_session_streams_in_order_to_the_end(tmp_path):
    with EngineClient.start_new(**TINY, teacher="typical", sessions_dir=str(tmp_path)) as client:
        assert stat.S_IMODE(client.socket_dir.stat().st_mode) == 0o700
        mode = client.socket_path.stat().st_mode
        assert stat.S_ISSOCK(mode) and stat.S_IMODE(mode) == 0o600
        rec = Recorder(client)
        rec.until(lambda m: m.type == "hello")
        client.take_over()  # the scripted teacher steers; the engine says so and carries on
        finished = rec.until(lambda m: m.type == "finished")
    assert finished.complete and client.returncode == 0
    kinds = [m.type for m in rec.messages]
    assert kinds[0] == "hello" and kinds[-1] == "finished"
    hello = rec.messages[0]
    assert hello.task == "push_button" and hello.stage_names and not hello.interactive
    phases = [(m.phase, m.round) for m in rec.of_type("status") if m.step is None]
    phases = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]  # one status a unit
    assert phases == [("demos", 0), ("training", 0), ("evaluating", 0), ("teaching", 1),
                      ("training", 1), ("evaluating", 1)]
    assert kinds.index("episode_done") > max(i for i, k in enumerate(kinds) if k == "step")
    assert [m.round for m in rec.of_type("round_done")] == [0, 1]
    assert rec.of_type("round_done")[1].record.stage_names == hello.stage_names
    steps = rec.of_type("step")
    assert [s.step for s in steps] == list(range(len(steps)))
    assert rec.of_type("episode_done")[0].summary.length == len(steps)
    assert any(m.level == "warning" and "scripted" in m.text for m in rec.of_type("log"))
    wrist, scene = rec.frames["wrist"], rec.frames["scene"]
    assert wrist and scene
    assert (wrist[0].width, wrist[0].height) == (128, 128) and scene[0].width > 128
    assert [f.step for f in wrist] == sorted(f.step for f in wrist)
    demo = load_episode(tmp_path / os.listdir(tmp_path)[0] / "episodes" / "demo_00000.npz")
    assert demo.scene_frames is None  # the scene camera is for the operator, not the demos
    taught = load_episode(tmp_path / os.listdir(tmp_path)[0] / "episodes" / "r01_e00000.npz")
    assert taught.scene_frames is not None and len(taught.scene_frames) == taught.length  # for playback


def test_keyboard_take_over_move_release_labels_the_saved_episode(tmp_path):
    with EngineClient.start_new(**TINY, teacher="keyboard", sessions_dir=str(tmp_path)) as client:
        rec = Recorder(client)
        first = rec.until(lambda m: m.type == "status" and m.phase == "teaching" and m.step is not None)
        assert first.gripper in (-1.0, 1.0)  # the commanded grip, for a take-over to keep
        client.pause(True)
        rec.status(paused=True)
        # Paused, the engine finishes at most the step in flight (however long a loaded machine
        # takes over it) and then takes none.
        assert len([m for m in rec.collect(1.0) if m.type == "step"]) <= 1
        client.speed(0.5)
        rec.status(speed=0.5, paused=True)
        client.speed(7)
        rec.until(lambda m: m.type == "log" and m.level == "warning" and "speed" in m.text)
        client.speed(1.0)
        client.pause(False)
        rec.status(paused=False, speed=1.0)
        rec.until(lambda m: m.type == "step")
        client.take_over()
        rec.status(control="operator", feedback="idle")
        sent = []
        for _ in range(4):
            sent.append(client.move((0.0, 0.01, 0.0), 0.0, 1.0))
            rec.status(applied_move=sent[-1])
        rec.status(feedback="idle")  # the dead-man latch lapsed: the arm holds still
        client.release()
        rec.status(control="agent")
        client.bad()
        rec.status(feedback="bad")
        client.abort()
        rec.until(lambda m: m.type == "episode_done")
        client.quit()
        finished = rec.until(lambda m: m.type == "finished")
    assert not finished.complete and client.returncode == 0
    assert len(client.move_latencies) == len(sent)

    session = tmp_path / os.listdir(tmp_path)[0]
    episode = load_episode(session / "episodes" / "r01_e00000.npz", frames=False)
    steps = rec.of_type("step")
    assert [s.source for s in steps] == [Source(v).name.lower() for v in episode.source]
    assert [s.feedback for s in steps] == [Feedback(v).name.lower() for v in episode.feedback]
    assert episode.info["interventions"] == 1 and episode.info["aborted"]
    teacher = [i for i, s in enumerate(episode.source) if s == Source.TEACHER]
    assert teacher == list(range(teacher[0], teacher[-1] + 1)) and teacher[0] > 0  # one take-over
    assert all(episode.source[: teacher[0]] == Source.AGENT)
    assert all(episode.source[teacher[-1] + 1 :] == Source.AGENT)
    applied = {m.step: m.applied_move for m in rec.of_type("status") if m.step is not None}
    for i in teacher:  # corrections exactly where a move was latched, idle elsewhere
        expected = Feedback.CORRECTION if applied[i] is not None else Feedback.IDLE
        assert episode.feedback[i] == expected
    assert episode.feedback[teacher[0]] == episode.feedback[teacher[-1]] == Feedback.IDLE
    assert sorted({a for a in applied.values() if a is not None}) == sent
    # One press of bad marks the steps its 0.25 s latch reaches (at least one; more when the
    # engine steps faster than the abort arrives): one run of them, after the hand-back.
    bad = [i for i in range(episode.length) if episode.feedback[i] == Feedback.BAD]
    assert bad and bad == list(range(bad[0], bad[-1] + 1)) and bad[0] > teacher[-1]
    agent = {Feedback(episode.feedback[i]) for i in range(episode.length) if i not in teacher}
    assert agent == {Feedback.GOOD, Feedback.BAD}


def test_a_killed_engine_is_reported_and_its_session_resumes(tmp_path):
    client = EngineClient.start_new(**TINY, teacher="expert", pace=True, sessions_dir=str(tmp_path))
    rec = Recorder(client)
    path = rec.until(lambda m: m.type == "hello").session
    rec.until(lambda m: m.type == "status" and (m.step or 0) >= 3)
    os.kill(client.process.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while client.alive and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not client.alive and client.returncode == -signal.SIGKILL
    assert "aia engine: session" in client.stderr_tail()
    with pytest.raises(EngineError):
        client.take_over()
    client.close()

    state = Session.open(path).state()
    assert sorted(state.demos) == [0] and sorted(state.evaluated) == [0] and not state.episodes

    # An app that goes away (no quit) stops the engine at the next step, cleanly.
    leaving = EngineClient.resume(path, pace=True)
    Recorder(leaving).until(lambda m: m.type == "status" and (m.step or 0) >= 2)
    leaving._sock.shutdown(socket.SHUT_RDWR)
    assert leaving.process.wait(30) == 0
    assert "stopped: the app disconnected" in leaving.stderr_tail()
    leaving.close()
    assert not Session.open(path).state().episodes

    with EngineClient.resume(path) as again:
        done = Recorder(again).until(lambda m: m.type == "finished")
    assert done.complete and again.returncode == 0
    state = Session.open(path).state()
    assert state.finished and sorted(state.episodes) == [(1, 0)]


def test_engine_errors_reach_the_client(tmp_path):
    with pytest.raises(EngineError, match="unknown task"):
        EngineClient.start_new(task="no_such_task", method="aia")
    with EngineClient.resume(tmp_path) as client:
        error = client.next_message(60)
        assert error.type == "error" and "not a session directory" in error.message
        client.process.wait(30)
    assert client.returncode == 1


def test_the_socket_must_be_in_a_private_directory(tmp_path):
    shared = tmp_path / "shared"
    shared.mkdir(mode=0o755)
    shared.chmod(0o755)
    with pytest.raises(EngineSetupError, match="0700"):
        listen(shared / "engine.sock")
    private = tmp_path / "private"
    private.mkdir(mode=0o700)
    server = listen(private / "engine.sock")
    server.close()
    assert stat.S_IMODE((private / "engine.sock").stat().st_mode) == 0o600


def test_the_client_imports_neither_torch_nor_pybullet():
    code = ("import aia_tui.client, sys; "
            "print([m for m in sys.modules if m.split('.')[0] in ('torch', 'pybullet')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
