"""The engine process (DESIGN §2): one teaching session, streamed to one terminal app.

    python -m aia_engine.server --socket PATH --task TASK --method METHOD [options]
    python -m aia_engine.server --socket PATH --resume SESSION

The app makes a private directory (mode 0700) and names a socket path inside it; the engine
listens there (socket mode 0600), takes exactly one client, says ``hello``, then runs the session:
status and control-timeline events go out in order, the wrist and scene views latest-wins.
Commands steer the keyboard teacher, pause, slow down or stop the session. A status goes out
at each phase and after each of its units (demonstration, epoch, evaluation episode, step). With the keyboard
teacher (and with ``--pace``) the engine paces itself at the control rate divided by the speed
factor; a scripted teacher otherwise runs flat out. A stop is safe at any step boundary: the
journal keeps everything saved, and a resume carries on from there.

Messages out (fields besides ``type``):

    hello          protocol, session, task, stage_names, max_steps, method, teacher, rounds,
                   episodes_per_round, interactive, paced, control_hz, speed, deadman_s,
                   scene_camera
    status         phase (starting/demos/training/evaluating/teaching), round, total (of the
                   phase), done (units of the phase done: demonstrations, epochs, evaluation
                   or teaching episodes), fraction (done/total), eta_s (seconds left at the
                   rate so far, null until it can be told; always null while teaching),
                   elapsed_s, paused, speed; during an episode also episode, step, source, feedback,
                   control (agent/operator), interventions, stages, success, applied_move (the
                   seq of the move this step applied, else null), episode_counts, counts
                   (n_pos, n_neg, n_cor, f_cor: the session's so far), alpha
    step           round, episode, step, source (agent/teacher), feedback (good/bad/correction/idle)
    episode_done   round, episode, summary (seed, success, length, stages, interventions, counts)
    train_progress round, epoch, epochs, loss, val_loss, and done, total, fraction, eta_s, elapsed_s
    eval_progress  round, done, total, and fraction, eta_s, elapsed_s
    round_done     round, record (aia_engine.teach.report.round_record)
    log            level (info/warning/error), text; a warning answers a command the engine
                   cannot use (a good or bad mark while the operator is in control: marks
                   label the robot's steps), an error a malformed one (see aia_engine.protocol)
    error          message (the session failed; the engine exits with status 1)
    finished       session, complete (false when stopped early), reason

Commands in: take_over, release, move (dpos [x, y, z], dyaw, gripper, seq), good, bad, abort,
pause (on), speed (factor, 0.05 to 1), quit. A command the engine cannot use gets a warning
``log``, a malformed frame an error ``log`` that names the problem; either way the session goes
on and the next frame is read. Bytes that cannot be frames at all get an error ``log`` and stop
the session, as a lost connection does: at the next safe point, everything saved kept.

Exit status: 0 finished or stopped (quit, the app went away), 1 the session failed (the app got
an ``error``), 2 bad usage.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import stat
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from aia_engine.data.atomic import DiskFullError
from aia_engine.data.session import SessionSpec
from aia_engine.errors import AiaError
from aia_engine.protocol import (
    MAX_COMMAND,
    PROTOCOL_VERSION,
    AbortCommand,
    BadCommand,
    Catalog,
    Counts,
    EpisodeDone,
    EpisodeSummary,
    Error,
    EvalProgress,
    Finished,
    Frame,
    GoodCommand,
    Hello,
    Log,
    Message,
    MessageReader,
    MessageWriter,
    MoveCommand,
    PauseCommand,
    ProtocolError,
    QuitCommand,
    ReleaseCommand,
    RoundDone,
    RoundRecord,
    SettingInfo,
    SpeedCommand,
    Status,
    Step,
    StreamError,
    TakeOverCommand,
    TaskInfo,
    TrainProgress,
    decode_command,
    is_finite_number,
    record_of,
)
from aia_engine.teach.events import Abort, Bad, Good, Move, Release, TakeOver
from aia_engine.teach.progress import PhaseClock

KEYBOARD = "keyboard"  # the keyboard teacher's name (teach/keyboard.py; imported late, it is heavy)

SPEED_RANGE = (0.05, 1.0)  # slow motion only: 1.0 is real time
ACCEPT_TIMEOUT_S = 60.0
REPLY_BACKLOG = 1000  # messages waiting to go out before the command reader holds back


class EngineSetupError(AiaError):
    pass


class SessionStopped(Exception):
    """Raised from a progress callback to end the session at a safe point."""


@dataclass(frozen=True)
class NewSession:
    """A session the engine creates: the options of `aia run`, plus the keyboard teacher."""

    task: str
    method: str
    teacher: str = KEYBOARD  # "keyboard" or a simulated profile name
    rounds: int = SessionSpec.rounds
    episodes_per_round: int = SessionSpec.episodes_per_round
    seed: int = SessionSpec.seed
    demos: int = SessionSpec.initial_demos
    eval_episodes: int = SessionSpec.eval_episodes
    workers: int = SessionSpec.eval_workers
    pretrain_updates: int = SessionSpec.pretrain_updates
    finetune_epochs: int = SessionSpec.finetune_epochs
    session: str | None = None  # directory (default: a new one under sessions_dir)
    sessions_dir: str | None = None

    def create(self):
        from aia_engine.teach.sessions import create_session, spec_from_options

        spec = spec_from_options(
            self.task, self.method, self.teacher, self.rounds, self.episodes_per_round, self.demos, self.seed,
            self.eval_episodes, self.workers, self.pretrain_updates, self.finetune_epochs,
        )
        return create_session(spec, self.session, self.sessions_dir)


def listen(socket_path: Path) -> socket.socket:
    """Listen on ``socket_path``, which must lie in a directory only this user can enter."""
    directory = socket_path.parent
    try:
        info = directory.stat()
    except FileNotFoundError:
        raise EngineSetupError(f"socket directory {directory} does not exist") from None
    if info.st_uid != os.getuid() or stat.S_IMODE(info.st_mode) != 0o700:
        raise EngineSetupError(
            f"socket directory {directory} must be owned by you with mode 0700 "
            f"(it has mode {stat.S_IMODE(info.st_mode):o}); make one with tempfile.mkdtemp()"
        )
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        server.bind(str(socket_path))
    except OSError as exc:
        server.close()
        raise EngineSetupError(f"cannot listen on {socket_path}: {exc.strerror}") from None
    os.chmod(socket_path, 0o600)
    server.listen(1)
    return server


def serve(
    socket_path: str | Path,
    *,
    new: NewSession | None = None,
    resume: str | Path | None = None,
    pace: bool = False,
    speed: float = 1.0,
    scene_camera: bool = True,
    accept_timeout: float = ACCEPT_TIMEOUT_S,
) -> int:
    """Run one session (``new`` or ``resume``) for one client; returns the exit status."""
    if (new is None) == (resume is None):
        raise ValueError("give exactly one of new= or resume=")
    socket_path = Path(socket_path)
    server = listen(socket_path)
    try:
        _preload()  # the heavy imports, while the app connects
        server.settimeout(accept_timeout)
        try:
            conn, _ = server.accept()
        except TimeoutError:
            raise EngineSetupError(f"no app connected within {accept_timeout:.0f} s") from None
        server.close()  # exactly one client
        conn.settimeout(None)
        engine = Engine(conn, pace=pace, speed=speed, scene_camera=scene_camera)
        return engine.run(new.create if new else lambda: _open(resume))
    finally:
        server.close()
        socket_path.unlink(missing_ok=True)


def _preload() -> None:
    import aia_engine.teach.loop  # noqa: F401  (torch, pybullet)


def _open(path):
    from aia_engine.data.session import Session

    return Session.open(Path(path))


class Engine:
    """One session on one connection: progress callbacks send, a reader thread takes commands.

    The session runs in the calling thread; the command reader only sets flags (pause, speed,
    stop) under ``cond`` and feeds the keyboard operator, so the session thread alone touches
    the simulator and decides, between steps, when to go on.
    """

    def __init__(self, conn: socket.socket, pace: bool, speed: float, scene_camera: bool) -> None:
        self.conn = conn
        self.writer = MessageWriter(conn, on_error=lambda exc: self.stop("the app disconnected"))
        self.pace = pace
        self.scene_camera = scene_camera
        self.speed = _check_speed(speed)
        self.paused = False
        self.stop_reason: str | None = None
        self.cond = threading.Condition()
        self.operator = None  # the KeyboardOperator when the teacher is the keyboard
        self.episode: EpisodeView | None = None
        self.phase = {"phase": "starting", "round": 0, "total": 0}
        self.clock = PhaseClock(0)
        self.next_tick = 0.0
        self.session = None

    # -- the session -----------------------------------------------------------------------

    def run(self, open_session) -> int:
        """Open the session and run it to its end or to a stop; returns the exit status."""
        try:
            self._run(open_session)
        except SessionStopped:
            _log_line(f"stopped: {self.stop_reason}")
            return self._finished(complete=False, reason=self.stop_reason)
        except DiskFullError as exc:
            where = f"session {self.session.path}" if self.session else "the new session"
            return self._fail(f"{where} stopped: {exc}. Everything saved before is intact; free some space, "
                              "then resume it")
        except AiaError as exc:
            return self._fail(str(exc))
        except Exception as exc:
            traceback.print_exc()
            return self._fail(f"engine failure: {type(exc).__name__}: {exc}")
        else:
            _log_line(f"session {self.session.path} finished")
            return self._finished(complete=True, reason="finished")
        finally:
            self.writer.close()  # sends what is queued first
            self.conn.close()

    def _run(self, open_session) -> None:
        from aia_engine.sim.world import CONTROL_HZ
        from aia_engine.teach.loop import run_session

        self.session = open_session()
        teacher = self._teacher(self.session)
        self.pace = self.pace or self.operator is not None
        self.control_hz = CONTROL_HZ
        self._hello(self.session)
        # Commands wait in the socket until now, so nothing goes out before the hello.
        threading.Thread(target=self._read_commands, name="engine-commands", daemon=True).start()
        run_session(self.session, teacher, self._progress(), scene_camera=self.scene_camera)

    def _finished(self, complete: bool, reason: str) -> int:
        self.writer.send(Finished(session=str(self.session.path), complete=complete, reason=reason))
        return 0

    def _fail(self, message: str) -> int:
        _log_line(f"error: {message}")
        self.writer.send(Error(message=message))
        return 1

    def _teacher(self, session):
        from aia_engine.teach.methods import method
        from aia_engine.teach.simulated import SimulatedHuman, profile

        spec = session.spec
        if spec.teacher == KEYBOARD:
            self.operator = KeyboardOperator()
            return self.operator
        corrects = method(spec.method).protocol != "evaluative"
        return SimulatedHuman(profile(spec.teacher), corrects=corrects)

    def _hello(self, session) -> None:
        from aia_engine.tasks.registry import task_class
        from aia_engine.teach.keyboard import DEADMAN_S, KEY_STEP_M, KEY_YAW_STEP_RAD

        spec = session.spec
        task = task_class(spec.task)
        _log_line(f"session {session.path}: {spec.task}, {spec.method}, teacher {spec.teacher}")
        self.writer.send(Hello(
            protocol=PROTOCOL_VERSION, session=str(session.path), task=spec.task,
            stage_names=tuple(task.stage_names), max_steps=task.max_steps, method=spec.method,
            teacher=spec.teacher, rounds=spec.rounds, episodes_per_round=spec.episodes_per_round,
            interactive=spec.teacher == KEYBOARD, paced=self.pace, control_hz=self.control_hz,
            speed=self.speed, deadman_s=DEADMAN_S, move_step_m=KEY_STEP_M,
            yaw_step_rad=KEY_YAW_STEP_RAD, scene_camera=self.scene_camera,
        ))

    def _progress(self):
        from aia_engine.teach.loop import Progress

        return Progress(
            message=self._on_message, phase=self._on_phase, demo_recorded=self._on_demo,
            episode_start=self._on_episode_start,
            episode_step=self._on_step, episode_done=self._on_episode_done,
            train_epoch=self._on_epoch, eval_episode=self._on_eval, round_done=self._on_round,
        )

    # -- progress callbacks (session thread) -------------------------------------------------

    def _on_message(self, text: str) -> None:
        _log_line(text)
        self.writer.send(Log(level="info", text=text))
        self._check_stop()

    def _on_phase(self, name: str, round_: int, total: int) -> None:
        self.phase = {"phase": name, "round": round_, "total": total}
        # A resumed session's demonstrations start part-way: their first report says where.
        self.clock = PhaseClock(total, done_at_start=None if name == "demos" else 0)
        self.episode = None
        self._send_status()
        self._check_stop()

    def _on_demo(self, done: int, total: int) -> None:
        self.clock.report(done)
        self._send_status()
        self._check_stop()

    def _on_episode_start(self, round_: int, index: int) -> None:
        self.episode = EpisodeView.start(self.session, round_, index)
        self.next_tick = time.monotonic()
        self._check_stop()

    def _on_step(self, record) -> None:
        applied = self.operator.applied_move(record) if self.operator else None
        if record.refused_mark and self.operator:
            self._reply("warning", refused_mark_text(record.refused_mark))
        self.episode.add(record, applied)
        episode, step = self.episode, self.episode.last_step
        self.writer.send(Step(round=episode.round, episode=episode.index,
                              **{k: step[k] for k in ("step", "source", "feedback")}))
        self._send_status()
        obs = record.result.observation
        self._send_frame("wrist", obs.rgb, record.step)
        if obs.scene is not None:
            self._send_frame("scene", obs.scene, record.step)
        self._between_steps()

    def _on_episode_done(self, round_: int, index: int, summary: dict) -> None:
        self.writer.send(EpisodeDone(round=round_, episode=index,
                                     summary=record_of(EpisodeSummary).convert(summary)))
        self.episode = None
        self.clock.report(index + 1)
        self._check_stop()

    # The status goes before the phase's own message, which an app may show in more detail.

    def _on_epoch(self, round_: int, epoch: int, loss: float, val: float | None) -> None:
        fields = self.clock.report(epoch)
        self._send_status()
        self.writer.send(TrainProgress(round=round_, epoch=epoch, epochs=self.phase["total"],
                                       loss=loss, val_loss=val, **fields))
        self._check_stop()

    def _on_eval(self, round_: int, done: int) -> None:
        fields = self.clock.report(done)
        self._send_status()
        self.writer.send(EvalProgress(round=round_, **fields))
        self._check_stop()

    def _on_round(self, round_: int, summary: dict) -> None:
        from aia_engine.teach.report import round_record

        record = record_of(RoundRecord).convert(round_record(self.session, round_))
        self.writer.send(RoundDone(round=round_, record=record))
        self._check_stop()

    def _send_status(self) -> None:
        progress = self.clock.fields()
        if self.phase["phase"] == "teaching":
            progress["eta_s"] = None  # the operator's pace, not a rate, decides
        with self.cond:
            status = {**self.phase, **progress, "paused": self.paused, "speed": self.speed}
        episode = self.episode  # the session thread may end it meanwhile
        if episode is not None:
            status.update(episode.status())
        self.writer.send(Status(**status))

    def _send_frame(self, camera: str, rgb, step: int) -> None:
        height, width = rgb.shape[:2]
        self.writer.send_frame(Frame(camera, width, height, step, rgb.tobytes()))

    def _check_stop(self) -> None:
        with self.cond:
            if self.stop_reason is not None:
                raise SessionStopped(self.stop_reason)

    def _between_steps(self) -> None:
        """Hold while paused; keep to the control rate when paced; stop if asked."""
        with self.cond:
            if self.pace:
                period = 1.0 / (self.control_hz * self.speed)
                self.next_tick = max(self.next_tick + period, time.monotonic() - period)  # no burst
            while self.stop_reason is None:
                if self.paused:
                    self.cond.wait()
                    self.next_tick = time.monotonic()  # go on at once, at the rate from there
                    continue
                delay = self.next_tick - time.monotonic() if self.pace else 0.0
                if delay <= 0:
                    break
                self.cond.wait(delay)
        self._check_stop()

    # -- commands (reader thread) ----------------------------------------------------------

    def _read_commands(self) -> None:
        """Read and carry out commands until the connection ends, then stop the session.

        No frame ends this loop: each malformed one gets an error reply. Whatever ends it (the
        app gone, bytes that are not frames, a fault in the reader itself), the session stops
        at its next safe point instead of running on with nobody able to steer or stop it.
        """
        reader = MessageReader(self.conn, max_length=MAX_COMMAND)
        reason = "the command reader stopped"
        try:
            while True:
                self.writer.wait_for_room(REPLY_BACKLOG)
                try:
                    payload = reader.read_payload()
                except StreamError as exc:
                    self._reply("error", f"{exc}; the session stops")
                    reason = "the app sent bytes that are not frames of the protocol"
                    return
                except ProtocolError as exc:  # a frame refused whole: the next one is read as usual
                    self._reply("error", f"refused a frame: {exc}")
                    continue
                self._carry_out(payload)
        except (EOFError, OSError):
            reason = "the app disconnected"
        except Exception as exc:
            traceback.print_exc()
            reason = f"the command reader failed ({type(exc).__name__}: {exc})"
        finally:
            self.stop(reason)

    def _carry_out(self, payload: bytes) -> None:
        """One command frame: done, or refused with a reply that says why."""
        try:
            self.handle(decode_command(payload))
        except ProtocolError as exc:
            self._reply("error", f"refused a command: {exc}")
        except CommandError as exc:
            self._reply("warning", str(exc))
        except Exception as exc:  # a fault in one command must not end the reading
            traceback.print_exc()
            self._reply("error", f"a command failed: {type(exc).__name__}: {exc}")

    def _reply(self, level: str, text: str) -> None:
        self.writer.send(Log(level=level, text=text))

    def handle(self, command: Message) -> None:
        """Carry out a command that ``decode_command`` accepted."""
        if isinstance(command, QuitCommand):
            self.stop("the app asked to quit")
        elif isinstance(command, PauseCommand):
            with self.cond:
                self.paused = command.on
                self.cond.notify_all()
            self._send_status()
        elif isinstance(command, SpeedCommand):
            speed = _check_speed(command.factor)
            with self.cond:
                self.speed = speed
                self.cond.notify_all()
            self._send_status()
        else:
            if self.operator is None:
                raise CommandError(f"{command.type} ignored: this session's teacher is scripted")
            self.operator.push_command(command)

    def stop(self, reason: str) -> None:
        with self.cond:
            if self.stop_reason is None:
                self.stop_reason = reason
            self.cond.notify_all()


class CommandError(ValueError):
    pass


def refused_mark_text(mark: str) -> str:
    return (f"{mark} mark not recorded: marks label the robot's own steps, and you are in control "
            "(your steps are corrections); release control to mark what the robot does")


def _check_speed(value) -> float:
    lo, hi = SPEED_RANGE
    if not is_finite_number(value) or not lo <= value <= hi:
        raise CommandError(f"speed must be a number from {lo} to {hi}, got {value!r}")
    return float(value)


SIMPLE_COMMANDS = {
    TakeOverCommand: TakeOver, ReleaseCommand: Release, GoodCommand: Good, BadCommand: Bad,
    AbortCommand: Abort,
}


@dataclass(frozen=True)
class NumberedMove(Move):
    """A move with the app's sequence number, echoed in the status of the step that applied it."""

    seq: int = 0


class KeyboardOperator:
    """The keyboard teacher, fed from the app's commands.

    Moves are numbered so a status can say which one its step applied (the app measures key to
    motion latency with it). Commands left over from before an episode are dropped at its start
    (a take-over pressed during retraining does not carry into the next episode), and an abort
    on the first step waits for the second: an episode needs at least one step to be saved.
    """

    name = KEYBOARD

    def __init__(self) -> None:
        from aia_engine.teach.keyboard import KeyboardTeacher

        self.keyboard = KeyboardTeacher()
        self.steps = 0
        self.move_in_step: int | None = None

    def push_command(self, command: Message) -> None:
        """Thread-safe: called by the engine's command reader."""
        if isinstance(command, MoveCommand):
            self.keyboard.push(NumberedMove(command.dpos, command.dyaw, command.gripper, command.seq))
        else:
            self.keyboard.push(SIMPLE_COMMANDS[type(command)]())

    def reset(self, env, seed: int) -> None:
        while not self.keyboard.inbox.empty():
            self.keyboard.inbox.get_nowait()
        self.keyboard.reset(env, seed)
        self.steps = 0

    def events(self, env, agent_action, in_control: bool) -> list:
        events = self.keyboard.events(env, agent_action, in_control)
        if self.steps == 0 and any(isinstance(e, Abort) for e in events):
            events = [e for e in events if not isinstance(e, Abort)]
            self.keyboard.push(Abort())
        self.steps += 1
        self.move_in_step = next((e.seq for e in events if isinstance(e, NumberedMove)), None)
        return events

    def applied_move(self, record) -> int | None:
        """The number of the move the step of ``record`` applied, if it applied one."""
        from aia_engine.data.labels import Feedback

        return self.move_in_step if record.feedback == Feedback.CORRECTION else None


class EpisodeView:
    """The live figures of the episode in flight: labels so far, counts and alpha with it."""

    def __init__(self, round_: int, index: int, method, base, demo_steps: int) -> None:
        self.round, self.index = round_, index
        self.method, self.base, self.demo_steps = method, base, demo_steps
        self.counts = [0, 0, 0]  # this episode's n_pos, n_neg, n_cor
        self.last_step: dict = {}

    @classmethod
    def start(cls, session, round_: int, index: int) -> "EpisodeView":
        from aia_engine.teach.methods import method
        from aia_engine.teach.processing import FeedbackCounts

        state = session.state()
        saved = state.episodes.values()
        base = FeedbackCounts(*(sum(e[k] for e in saved) for k in ("n_pos", "n_neg", "n_cor")))
        demo_steps = sum(e.get("length", 0) for e in state.demos.values())
        return cls(round_, index, method(session.spec.method), base, demo_steps)

    def add(self, record, applied_move: int | None) -> None:
        from aia_engine.data.labels import Feedback, Source

        source, feedback = Source(record.source), Feedback(record.feedback)
        if source == Source.AGENT and feedback in (Feedback.GOOD, Feedback.BAD):
            self.counts[int(feedback == Feedback.BAD)] += 1
        if feedback == Feedback.CORRECTION:
            self.counts[2] += 1
        self.last_step = {
            "step": record.step, "source": source.name.lower(), "feedback": feedback.name.lower(),
            "control": "operator" if source == Source.TEACHER else "agent",
            "interventions": record.interventions,
            "stages": [bool(s) for s in record.result.stages],
            "success": bool(record.result.success), "applied_move": applied_move,
            "gripper": float(record.result.action[7]),  # so a take-over keeps the agent's grip
        }

    def status(self) -> dict:
        from aia_engine.teach.processing import FeedbackCounts, alpha_for

        total = self.base + FeedbackCounts(*self.counts)
        return {
            "episode": self.index, **self.last_step,
            "episode_counts": Counts(*self.counts),
            "counts": Counts(**total.as_dict()), "alpha": alpha_for(self.method, total, self.demo_steps),
        }


def _log_line(text: str) -> None:
    print(f"aia engine: {text}", file=sys.stderr, flush=True)


# -- command line ----------------------------------------------------------------------------


def speed_factor(text: str) -> float:
    try:
        return _check_speed(float(text))
    except (ValueError, CommandError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    from aia_engine.cli.common import add_spec_options, existing_dir, output_dir

    parser = argparse.ArgumentParser(
        prog="python -m aia_engine.server", description="run one teaching session for one app"
    )
    parser.add_argument("--socket", help="Unix socket path, in a 0700 directory")
    parser.add_argument("--catalog", action="store_true",
                        help="print the catalog (tasks, methods, teacher profiles, session settings) "
                             "as one JSON line and exit")
    parser.add_argument("--resume", metavar="SESSION", type=existing_dir, help="continue this session directory")
    add_spec_options(parser, overrides={"teacher": {"default": NewSession.teacher}})
    parser.add_argument("--session", type=output_dir,
                        help="session directory, used as given: it wins over --sessions-dir "
                             "(default: a new one under the sessions directory)")
    parser.add_argument("--sessions-dir", type=output_dir, help="where the new session is made without --session")
    parser.add_argument("--pace", action="store_true",
                        help="pace a scripted teacher at the control rate (the keyboard always is)")
    parser.add_argument("--speed", type=speed_factor, default=1.0,
                        help="slow-motion factor (1 = real time)")
    parser.add_argument("--no-scene-camera", action="store_true",
                        help="do not render the scene view during teaching episodes")
    parser.add_argument("--accept-timeout", type=float, default=ACCEPT_TIMEOUT_S,
                        help="seconds to wait for the app to connect")
    return parser


def spec_settings() -> tuple[SettingInfo, ...]:
    """SessionSpec's whole-number settings, as the catalog describes them to a form."""
    from aia_engine.cli.common import spec_option
    from aia_engine.data.session import spec_fields

    return tuple(
        SettingInfo(name=f.name, label=f.metadata["label"], option=spec_option(f.name), default=f.default,
                    low=f.metadata["range"][0], high=f.metadata["range"][1], help=f.metadata["help"])
        for f in spec_fields() if "range" in f.metadata
    )


def catalog() -> Catalog:
    """The tasks (with their stages), methods, teacher profiles and session settings."""
    from aia_engine.tasks.registry import task_class, task_names
    from aia_engine.teach.methods import methods
    from aia_engine.teach.simulated import PROFILES

    settings = spec_settings()
    return Catalog(
        tasks={n: TaskInfo(task_class(n).description, tuple(task_class(n).stage_names)) for n in task_names()},
        methods={n: m.description for n, m in methods().items()},
        profiles={n: p.description for n, p in PROFILES.items()},
        settings=settings,
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.catalog:
        # One line on stdout, last: the simulator may print a banner before it.
        print(json.dumps(catalog().to_dict(), separators=(",", ":")), flush=True)
        return 0
    if not args.socket:
        parser.error("the engine needs --socket PATH (or --catalog)")
    new = None
    if args.resume:
        given = [f"--{name}" for name in ("task", "method") if getattr(args, name)]
        if given:
            parser.error(f"--resume continues a session as it was created; drop {', '.join(given)}")
    elif not (args.task and args.method):
        parser.error("a new session needs --task and --method (or --resume SESSION)")
    else:
        new = NewSession(
            task=args.task, method=args.method, teacher=args.teacher, rounds=args.rounds,
            episodes_per_round=args.episodes_per_round, seed=args.seed, demos=args.demos,
            eval_episodes=args.eval_episodes, workers=args.workers,
            pretrain_updates=args.pretrain_updates, finetune_epochs=args.finetune_epochs,
            session=args.session, sessions_dir=args.sessions_dir,
        )
    try:
        return serve(args.socket, new=new, resume=args.resume, pace=args.pace, speed=args.speed,
                     scene_camera=not args.no_scene_camera, accept_timeout=args.accept_timeout)
    except AiaError as exc:
        _log_line(f"error: {exc}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
