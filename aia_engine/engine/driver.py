"""The engine's session driver: the session runs in this thread, its progress goes out as
protocol messages, and a reader thread carries out the app's commands between its steps."""

from __future__ import annotations

import socket
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from aia_engine.data.atomic import DiskFullError
from aia_engine.data.session import KEYBOARD_TEACHER as KEYBOARD
from aia_engine.data.session import Session, SessionSpec
from aia_engine.engine.episode_view import EpisodeView
from aia_engine.engine.operator import KeyboardOperator
from aia_engine.engine.transport import ACCEPT_TIMEOUT_S, accept_one, log_line
from aia_engine.errors import AiaError
from aia_engine.protocol import (
    MAX_COMMAND,
    PROTOCOL_VERSION,
    EpisodeDone,
    EpisodeSummary,
    Error,
    EvalProgress,
    Finished,
    Frame,
    Hello,
    Log,
    Message,
    MessageReader,
    MessageWriter,
    PauseCommand,
    ProtocolError,
    QuitCommand,
    RoundDone,
    RoundRecord,
    SpeedCommand,
    Status,
    Step,
    StreamError,
    TrainProgress,
    decode_command,
    record_of,
    speed_problem,
)
from aia_engine.sim.world import CONTROL_HZ
from aia_engine.tasks.registry import task_class
from aia_engine.teach.keyboard import DEADMAN_S, KEY_STEP_M, KEY_YAW_STEP_RAD
from aia_engine.teach.loop import Progress, run_session
from aia_engine.teach.progress import PhaseClock
from aia_engine.teach.report import round_record
from aia_engine.teach.sessions import create_session
from aia_engine.teach.simulated import teacher_for

REPLY_BACKLOG = 1000  # messages waiting to go out before the command reader holds back


class SessionStopped(Exception):
    """Raised from a progress callback to end the session at a safe point."""


@dataclass(frozen=True)
class NewSession:
    """A session the engine creates: its spec, and where (the options of `aia run`)."""

    spec: SessionSpec
    session: str | None = None  # directory (default: a new one under sessions_dir)
    sessions_dir: str | None = None

    def create(self):
        return create_session(self.spec, self.session, self.sessions_dir)


def serve(
    server: socket.socket,
    *,
    new: NewSession | None = None,
    resume: str | Path | None = None,
    pace: bool = False,
    speed: float = 1.0,
    scene_camera: bool = True,
    accept_timeout: float = ACCEPT_TIMEOUT_S,
) -> int:
    """Run one session (``new`` or ``resume``) for the one client of the listening ``server``;
    returns the exit status."""
    if (new is None) == (resume is None):
        raise ValueError("give exactly one of new= or resume=")
    conn = accept_one(server, accept_timeout)
    engine = Engine(conn, pace=pace, speed=speed, scene_camera=scene_camera)
    return engine.run(new.create if new else lambda: Session.open(Path(resume)))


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
        self.speed = check_speed(speed)
        self.paused = False
        self.stop_reason: str | None = None
        self.cond = threading.Condition()
        self.operator = None  # the KeyboardOperator when the teacher is the keyboard
        self.episode: EpisodeView | None = None
        self.figures: dict = {}  # the session's counts and alpha between episodes
        self.refusing: str | None = None  # the mark the last step refused (a held key: each step)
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
            log_line(f"stopped: {self.stop_reason}")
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
            log_line(f"session {self.session.path} finished")
            return self._finished(complete=True, reason="finished")
        finally:
            self.writer.close()  # sends what is queued first
            self.conn.close()

    def _run(self, open_session) -> None:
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
        log_line(f"error: {message}")
        self.writer.send(Error(message=message))
        return 1

    def _teacher(self, session):
        teacher = teacher_for(session.spec, keyboard=KeyboardOperator())
        self.operator = teacher if isinstance(teacher, KeyboardOperator) else None
        return teacher

    def _hello(self, session) -> None:
        spec = session.spec
        task = task_class(spec.task)
        log_line(f"session {session.path}: {spec.task}, {spec.method}, teacher {spec.teacher}")
        self.writer.send(Hello(
            protocol=PROTOCOL_VERSION, session=str(session.path), task=spec.task,
            stage_names=tuple(task.stage_names), max_steps=task.max_steps, method=spec.method,
            teacher=spec.teacher, rounds=spec.rounds, episodes_per_round=spec.episodes_per_round,
            interactive=spec.teacher == KEYBOARD, paced=self.pace, control_hz=self.control_hz,
            speed=self.speed, deadman_s=DEADMAN_S, move_step_m=KEY_STEP_M,
            yaw_step_rad=KEY_YAW_STEP_RAD, scene_camera=self.scene_camera,
        ))

    def _progress(self):
        return Progress(
            message=self._on_message, phase=self._on_phase, demo_recorded=self._on_demo,
            episode_start=self._on_episode_start,
            episode_step=self._on_step, episode_done=self._on_episode_done,
            train_epoch=self._on_epoch, eval_episode=self._on_eval, round_done=self._on_round,
        )

    # -- progress callbacks (session thread) -------------------------------------------------

    def _on_message(self, text: str) -> None:
        log_line(text)
        self.writer.send(Log(level="info", text=text))
        self._check_stop()

    def _on_phase(self, name: str, round_: int, total: int) -> None:
        self.phase = {"phase": name, "round": round_, "total": total}
        # A resumed session's demonstrations start part-way: their first report says where.
        self.clock = PhaseClock(total, done_at_start=None if name == "demos" else 0)
        self.episode = None
        self.figures = EpisodeView.session_figures(self.session)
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
        if record.refused_mark and self.operator and record.refused_mark != self.refusing:
            self._reply("warning", refused_mark_text(record.refused_mark))  # once per held stretch
        self.refusing = record.refused_mark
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
        self.figures = EpisodeView.session_figures(self.session)
        self.clock.report(index + 1)
        self._check_stop()

    # The status goes before the phase's own message, which an app may show in more detail.

    def _on_epoch(self, round_: int, epoch: int, loss: float, val: float | None) -> None:
        if self.clock.done == 0 and epoch > 1:  # a pre-training resumed part-way reports where first
            self.clock = PhaseClock(self.clock.total, done_at_start=epoch)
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
        status.update(episode.status() if episode is not None else self.figures)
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
            speed = check_speed(command.factor)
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


def check_speed(value) -> float:
    problem = speed_problem(value)
    if problem:
        raise CommandError(problem)
    return float(value)
