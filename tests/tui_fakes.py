"""Stand-ins for the engine and its data, for the terminal app's tests (no simulator, no torch).

``FakeClient`` speaks the API of ``aia_tui.client.EngineClient``; the test plays the engine by
calling ``begin_episode`` / ``tick`` / ``end_episode`` / ``die``. Its steps follow the same
labelling rules as ``aia_engine.teach.rollout`` so a test can check that what the operator
pressed is what the episode records.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import numpy as np

from aia_engine.data.episode import Episode, save_episode
from aia_engine.data.journal import Journal
from aia_engine.data.labels import Feedback, Source
from aia_engine.teach.keyboard import KEY_STEP_M, KEY_YAW_STEP_RAD
from aia_engine.protocol import PROTOCOL_VERSION, Catalog, Frame, TaskInfo, decode_message
from aia_engine.cli.common import spec_settings

STAGES = ("correct trajectory", "grasp [b]block[/b]", "lift")


def fake_catalog(tasks: dict[str, tuple[str, list[str]]], methods: dict[str, str], profiles: dict[str, str]) -> Catalog:
    """A catalog as the engine serves it (with the session settings of SessionSpec), of these
    tasks (name -> description, stages), methods and profiles."""
    return Catalog(tasks={name: TaskInfo(description, tuple(stages)) for name, (description, stages) in tasks.items()},
                   methods=methods, profiles=profiles, settings=spec_settings())


def gradient(height: int, width: int, phase: int = 0) -> np.ndarray:
    y, x = np.indices((height, width))
    return np.stack([(x * 2 + phase) % 256, (y * 2) % 256, ((x + y) + 3 * phase) % 256], -1).astype(np.uint8)


class FakeClient:
    """An engine driven by the test: what the app sends is recorded and acted on."""

    instances: list["FakeClient"] = []

    def __init__(self, options: dict, session: Path, resumed: bool = False) -> None:
        self.options, self.session, self.resumed = options, Path(session), resumed
        self.sent: list[dict] = []
        self._messages: list[dict] = []
        self._frames: dict[str, Frame] = {}
        self._lock = threading.Lock()
        self.alive, self.returncode, self.stderr = True, None, "aia engine: started\n"
        self.move_latencies: list[float] = []
        self.control, self.interventions, self.marked, self.pending_move = "agent", 0, None, None
        self.labels: list[tuple[int, int]] = []
        self.round, self.episode, self.step = 1, 0, 0
        self.counts = {"n_pos": 0, "n_neg": 0, "n_cor": 0, "f_cor": None}
        self.hello(method=options.get("method", "aia"), teacher=options.get("teacher", "keyboard"),
                   rounds=options.get("rounds", 2), episodes_per_round=options.get("episodes_per_round", 2),
                   interactive=options.get("teacher", "keyboard") == "keyboard")

    # -- the client API ------------------------------------------------------------------------

    @classmethod
    def factory(cls, session: Path):
        """A class-like object whose start_new/resume make FakeClients on ``session``."""

        class Factory:
            @staticmethod
            def start_new(**options):
                client = cls(options, session)
                cls.instances.append(client)
                return client

            @staticmethod
            def resume(session_path, **options):
                client = cls({**options, "teacher": "keyboard"}, Path(session_path), resumed=True)
                cls.instances.append(client)
                return client

        return Factory

    def send(self, message: dict) -> None:
        if not self.alive:
            raise RuntimeError("the engine is not running")
        self.sent.append(message)
        kind = message["type"]
        if kind == "take_over" and self.control == "agent":
            self.control, self.interventions = "operator", self.interventions + 1
        elif kind == "release":
            self.control = "agent"
        elif kind == "move":
            self.pending_move = message
        elif kind in ("good", "bad"):
            self.marked = kind

    def take_over(self):
        self.send({"type": "take_over"})

    def release(self):
        self.send({"type": "release"})

    def move(self, dpos, dyaw=0.0, gripper=1.0):
        self.send({"type": "move", "dpos": list(dpos), "dyaw": dyaw, "gripper": gripper})

    def good(self):
        self.send({"type": "good"})

    def bad(self):
        self.send({"type": "bad"})

    def abort(self):
        self.send({"type": "abort"})

    def pause(self, on):
        self.send({"type": "pause", "on": on})

    def speed(self, factor):
        self.send({"type": "speed", "factor": factor})

    def quit(self):
        self.send({"type": "quit"})

    def latest_frame(self, camera):
        with self._lock:
            return self._frames.pop(camera, None)

    def drain(self):
        with self._lock:
            out, self._messages = self._messages, []
        return out

    def stderr_tail(self, lines: int = 20) -> str:
        return "\n".join(self.stderr.splitlines()[-lines:])

    def close(self):
        self.alive = False

    # -- playing the engine --------------------------------------------------------------------

    def emit(self, **message) -> None:
        """Send ``message`` as the engine would: decoded and checked as the real client does."""
        typed = decode_message(message)
        with self._lock:
            self._messages.append(typed)

    def hello(self, **fields) -> None:
        """A hello as the engine sends it, with ``fields`` replaced."""
        self.emit(**{
            "type": "hello", "protocol": PROTOCOL_VERSION, "session": str(self.session), "task": "pick_and_lift",
            "stage_names": list(STAGES), "max_steps": 40, "method": "aia", "teacher": "keyboard", "rounds": 2,
            "episodes_per_round": 2, "interactive": True, "paced": True, "control_hz": 20.0, "speed": 1.0,
            "deadman_s": 0.25, "move_step_m": KEY_STEP_M, "yaw_step_rad": KEY_YAW_STEP_RAD, "scene_camera": True,
            **fields})

    def frame(self, camera: str, rgb: np.ndarray) -> None:
        with self._lock:
            self._frames[camera] = Frame(camera, rgb.shape[1], rgb.shape[0], self.step, rgb.tobytes())

    def begin_episode(self, round_: int = 1, episode: int = 0) -> None:
        self.round, self.episode, self.step, self.labels = round_, episode, 0, []
        self.control, self.pending_move, self.marked, self.interventions = "agent", None, None, 0
        self.emit(type="status", phase="teaching", round=round_, total=2, paused=False, speed=1.0)

    def tick(self) -> tuple[int, int]:
        """One control step, labelled as the rollout labels it."""
        if self.control == "operator":
            source, feedback = Source.TEACHER, Feedback.CORRECTION if self.pending_move else Feedback.IDLE
        else:
            source, feedback = Source.AGENT, Feedback.BAD if self.marked == "bad" else Feedback.GOOD
            self.counts["n_neg" if feedback == Feedback.BAD else "n_pos"] += 1
        if feedback == Feedback.CORRECTION:
            self.counts["n_cor"] += 1
        self.pending_move, self.marked = None, None
        self.labels.append((int(source), int(feedback)))
        stages = [True, self.step > 2, False]
        self.emit(type="step", round=self.round, episode=self.episode, step=self.step,
                  source=Source(source).name.lower(), feedback=Feedback(feedback).name.lower())
        self.emit(type="status", phase="teaching", round=self.round, total=2, paused=False, speed=1.0,
                  episode=self.episode, step=self.step, control=self.control, interventions=self.interventions,
                  stages=stages, counts=dict(self.counts), episode_counts=dict(self.counts), alpha=1.2)
        self.frame("wrist", gradient(128, 128, self.step))
        self.frame("scene", gradient(144, 192, self.step))
        self.step += 1
        return int(source), int(feedback)

    def end_episode(self) -> Path:
        """Save the episode as the engine would (file, then journal event) and say so."""
        path = write_episode(self.session, self.round, self.episode, self.labels)
        summary = {"success": False, "length": len(self.labels), "interventions": self.interventions,
                   "stages": [1, 1, 0], **{k: v for k, v in self.counts.items() if k != "f_cor"}}
        Journal(self.session / "journal.jsonl").append(
            "episode_saved", round=self.round, index=self.episode, file=str(path.relative_to(self.session)),
            seed=self.episode, **summary)
        self.emit(type="episode_done", round=self.round, episode=self.episode, summary=summary)
        return path

    def die(self, code: int = 1, last_words: str = "Traceback (most recent call last):\n  boom [red]x[/red]") -> None:
        self.stderr += last_words + "\n"
        self.alive, self.returncode = False, code

    def run_at(self, hz: float, seconds: float, until=None, longest: float = 120.0) -> threading.Thread:
        """Tick in a thread at ``hz`` (an engine at the control rate) for ``seconds``, and then on
        while ``until()`` is false, ``longest`` seconds at most: a test that waits for the app to
        do something while frames come does not depend on how loaded the machine is."""

        def loop():
            start = time.monotonic()
            next_tick = start
            while self.alive:
                now = time.monotonic()
                if now >= start + longest or (now >= start + seconds and (until is None or until())):
                    break
                self.tick()
                next_tick += 1 / hz
                time.sleep(max(0.0, next_tick - time.monotonic()))

        thread = threading.Thread(target=loop, daemon=True)
        thread.start()
        return thread


def write_episode(session: Path, round_: int, index: int, labels: list[tuple[int, int]]) -> Path:
    n = len(labels)
    source = np.array([s for s, _ in labels], np.uint8)
    feedback = np.array([f for _, f in labels], np.uint8)
    episode = Episode(
        task="pick_and_lift", seed=index, frames=np.stack([gradient(128, 128, t) for t in range(n)]),
        scene_frames=np.stack([gradient(144, 192, t) for t in range(n)]),
        proprio=np.zeros((n, 8), np.float32), actions=np.zeros((n, 8), np.float32), source=source,
        feedback=feedback, stages=np.array([[True, t > 2, False] for t in range(n)]), stage_names=STAGES,
        success=False, info={"round": round_},
    )
    path = session / "episodes" / (f"demo_{index:05d}.npz" if round_ == 0 else f"r{round_:02d}_e{index:05d}.npz")
    save_episode(episode, path)
    return path


def make_session(root: Path, name: str, rounds: int = 2, evaluated: int = 2, finished: bool = True,
                 spec: dict | None = None) -> Path:
    """A small session directory as the engine writes it (one demo, one episode per round)."""
    path = root / name
    for sub in ("episodes", "checkpoints", "evals"):
        (path / sub).mkdir(parents=True, exist_ok=True)
    spec = {"task": "pick_and_lift", "method": "aia", "teacher": "keyboard", "rounds": rounds,
            "episodes_per_round": 1, "initial_demos": 1, "seed": 0, "eval_episodes": 4, "eval_workers": 1,
            "pretrain_updates": 5, "finetune_epochs": 1, "name": "", **(spec or {})}
    (path / "session.json").write_text(json.dumps({"schema": 1, "created": "2026-12-12T10:00:00+0000", "spec": spec}))
    journal = Journal(path / "journal.jsonl")
    journal.append("created", spec=spec)
    demo = write_episode(path, 0, 0, [(Source.DEMO, Feedback.GOOD)] * 5)
    journal.append("demo_saved", index=0, file=str(demo.relative_to(path)), seed=0, length=5)
    for r in range(evaluated + 1):
        if r > 0:
            labels = [(Source.AGENT, Feedback.GOOD)] * 3 + [(Source.AGENT, Feedback.BAD)] * 2 + \
                [(Source.TEACHER, Feedback.CORRECTION)] * 4 + [(Source.TEACHER, Feedback.IDLE)] + \
                [(Source.AGENT, Feedback.GOOD)] * 2
            episode = write_episode(path, r, 0, labels)
            journal.append("episode_saved", round=r, index=0, file=str(episode.relative_to(path)), seed=r,
                           success=r % 2 == 0, length=len(labels), stages=[1, 1, 0], interventions=1,
                           n_pos=5, n_neg=2, n_cor=4)
            journal.append("trained", round=r, alpha=1.2, train_loss=0.5 / r, seconds=1.0, epochs=1)
        else:
            journal.append("trained", round=0, train_loss=0.9, seconds=1.0, epochs=5)
        rate = 0.25 * r
        (path / "evals" / f"round_{r:02d}.json").write_text(json.dumps({"stage_names": list(STAGES)}))
        journal.append("evaluated", round=r, file=f"evals/round_{r:02d}.json", success_rate=rate,
                       interval95=[0.0, min(1.0, rate + 0.3)], stage_rates=[1.0, min(1.0, 0.3 + rate), rate],
                       mean_length=30.0, seconds=1.0)
    if finished:
        journal.append("finished")
    return path
