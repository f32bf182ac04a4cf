"""The app's end of the engine connection (standard library and aia_engine.protocol only).

``EngineClient`` spawns the engine as its own OS process (``python -m aia_engine.server``, never
a fork of the threaded UI), connects to its socket in a private 0700 directory and reads in a
thread: the newest frame per camera waits in a slot (latest wins, never a backlog), every other
message waits in order in a queue, typed (``aia_engine.protocol``): a message the protocol does
not know, or one whose fields are wrong, is refused and an error ``Log`` saying so takes its place,
and a hello of another protocol version is answered with an ``Error``. Commands go out at once,
under a lock, from any thread, and are never dropped; once the engine is gone, sending raises
``EngineError``.
"""

from __future__ import annotations

import collections
import itertools
import os
import queue
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from pathlib import Path

from aia_engine.protocol import (
    COMMANDS,
    PROTOCOL_VERSION,
    AbortCommand,
    BadCommand,
    Error,
    Frame,
    GoodCommand,
    Hello,
    Log,
    Message,
    MessageReader,
    MoveCommand,
    PauseCommand,
    ProtocolError,
    QuitCommand,
    ReleaseCommand,
    SpeedCommand,
    Status,
    StreamError,
    TakeOverCommand,
    decode_message,
    encode_message,
)

ENGINE = [sys.executable, "-m", "aia_engine.server"]  # the engine process's command
CONNECT_TIMEOUT_S = 30.0
CLOSE_TIMEOUT_S = 10.0
STDERR_LINES = 200


class EngineError(Exception):
    """The engine could not start, or is gone; the message says why (with its last words)."""


def engine_arguments(options: dict) -> list[str]:
    """``episodes_per_round=2`` -> ``--episodes-per-round 2``; ``True`` is a bare flag."""
    args: list[str] = []
    for name, value in options.items():
        flag = "--" + name.replace("_", "-")
        if value is True:
            args.append(flag)
        elif value is not None and value is not False:
            args += [flag, str(value)]
    return args


class EngineClient:
    """A running engine and the connection to it."""

    def __init__(self, arguments: list[str], connect_timeout: float = CONNECT_TIMEOUT_S,
                 engine: list[str] = ENGINE) -> None:
        self.socket_dir = Path(tempfile.mkdtemp(prefix="aia-engine-"))
        os.chmod(self.socket_dir, 0o700)
        # Removed on close, or at exit if the app never closes.
        self._cleanup = weakref.finalize(self, shutil.rmtree, self.socket_dir, ignore_errors=True)
        self.socket_path = self.socket_dir / "engine.sock"
        self.hello: Hello | None = None
        self._messages: queue.SimpleQueue[Message] = queue.SimpleQueue()
        self._frames: dict[str, Frame] = {}
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._moves = itertools.count(1)
        self._moves_sent: dict[int, float] = {}
        self._latencies: collections.deque[float] = collections.deque(maxlen=1000)
        self._stderr: collections.deque[str] = collections.deque(maxlen=STDERR_LINES)
        self._sock: socket.socket | None = None
        command = [*engine, "--socket", str(self.socket_path)]
        self.process = subprocess.Popen(
            [*command, *arguments],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            start_new_session=True,  # the terminal's signals are the app's, not the engine's
        )
        self._stderr_thread = threading.Thread(
            target=self._read_stderr, name="engine-stderr", daemon=True
        )
        self._stderr_thread.start()
        try:
            self._sock = self._connect(connect_timeout)
        except BaseException:
            self._kill()
            self._cleanup()
            raise
        self._reader = threading.Thread(target=self._read, name="engine-reader", daemon=True)
        self._reader.start()

    @classmethod
    def start_new(cls, **options) -> "EngineClient":
        """A new session: options as ``python -m aia_engine.server --help`` lists them
        (task, method, teacher, rounds, episodes_per_round, demos, eval_episodes, workers, ...)."""
        return cls(engine_arguments(options))

    @classmethod
    def resume(cls, session_path, **options) -> "EngineClient":
        """Carry on with the session in ``session_path`` (options: pace, speed, ...)."""
        return cls(["--resume", str(session_path), *engine_arguments(options)])

    # -- commands --------------------------------------------------------------------------

    def send(self, command: Message) -> None:
        if type(command) not in COMMANDS.values():
            valid = ", ".join(sorted(COMMANDS))
            raise ValueError(f"not a command: {command!r}; commands: {valid}")
        data = encode_message(command)
        with self._send_lock:
            try:
                self._sock.sendall(data)
            except OSError as exc:
                raise EngineError(f"the engine is gone ({exc}){self._last_words()}") from None

    def take_over(self) -> None:
        self.send(TakeOverCommand())

    def release(self) -> None:
        self.send(ReleaseCommand())

    def move(self, dpos, dyaw: float = 0.0, gripper: float = 1.0) -> int:
        """Latch an end-effector motion (metres and radians per step; gripper >= 0 open, < 0 close);
        returns the move's number, which the status of the step that applies it echoes."""
        seq = next(self._moves)
        command = MoveCommand(tuple(float(v) for v in dpos), float(dyaw), float(gripper), seq)
        with self._lock:
            self._moves_sent[seq] = time.monotonic()
        self.send(command)
        return seq

    def good(self) -> None:
        self.send(GoodCommand())

    def bad(self) -> None:
        self.send(BadCommand())

    def abort(self) -> None:
        self.send(AbortCommand())

    def pause(self, on: bool) -> None:
        self.send(PauseCommand(bool(on)))

    def speed(self, factor: float) -> None:
        self.send(SpeedCommand(float(factor)))

    def quit(self) -> None:
        self.send(QuitCommand())

    # -- what came in ----------------------------------------------------------------------

    def latest_frame(self, camera: str) -> Frame | None:
        """The newest frame of ``camera``, or None if none came since the last call."""
        with self._lock:
            return self._frames.pop(camera, None)

    def drain(self) -> list[Message]:
        """The ordered messages received since the last call (or ``next_message``)."""
        out = []
        while True:
            try:
                out.append(self._messages.get_nowait())
            except queue.Empty:
                return out

    def next_message(self, timeout: float | None = None) -> Message | None:
        """Wait for the next ordered message; None after ``timeout`` seconds without one."""
        try:
            return self._messages.get(timeout=timeout)
        except queue.Empty:
            return None

    @property
    def move_latencies(self) -> list[float]:
        """Seconds from ``move()`` to the status of the first step that applied that move."""
        with self._lock:
            return list(self._latencies)

    @property
    def alive(self) -> bool:
        return self.process.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.process.poll()

    def stderr_tail(self, lines: int = 20) -> str:
        """The last lines the engine printed (to show when it dies)."""
        return "\n".join(list(self._stderr)[-lines:])

    def close(self, timeout: float = CLOSE_TIMEOUT_S) -> int | None:
        """Ask the engine to stop at its next safe point, wait, kill it after ``timeout``."""
        if self.alive:
            try:
                self.quit()
            except EngineError:
                pass
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self._kill()
        try:
            self._sock.shutdown(socket.SHUT_RDWR)  # wakes the reader
        except OSError:
            pass
        self._sock.close()
        self._reader.join(2.0)
        self._stderr_thread.join(2.0)
        self._cleanup()
        return self.returncode

    def __enter__(self) -> "EngineClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- internals -------------------------------------------------------------------------

    def _connect(self, timeout: float) -> socket.socket:
        deadline = time.monotonic() + timeout
        while True:
            if self.process.poll() is not None:
                status = self.process.returncode
                raise EngineError(f"the engine exited with status {status}{self._last_words()}")
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                sock.connect(str(self.socket_path))
                return sock
            except (FileNotFoundError, ConnectionRefusedError):
                sock.close()
            if time.monotonic() > deadline:
                raise EngineError(
                    f"the engine did not open its socket within {timeout:.0f} s{self._last_words()}"
                )
            time.sleep(0.02)

    def _read(self) -> None:
        reader = MessageReader(self._sock)
        while True:
            try:
                item = reader.read()
                received = time.monotonic()
                if isinstance(item, Frame):
                    with self._lock:
                        self._frames[item.camera] = item
                    continue
                message = decode_message(item)
            except (EOFError, OSError, StreamError):
                return
            except ProtocolError as exc:  # this message refused; the next one is read as usual
                self._messages.put(Log(level="error", text=f"refused a message from the engine: {exc}"))
                continue
            if isinstance(message, Hello):
                self.hello = message
                if message.protocol != PROTOCOL_VERSION:
                    self._messages.put(Error(
                        f"the engine speaks protocol {message.protocol}, this app {PROTOCOL_VERSION}: "
                        "the app and the engine come from different installs; reinstall aia-studio"))
                    return
            elif isinstance(message, Status) and message.applied_move is not None:
                self._note_applied(message.applied_move, received)
            self._messages.put(message)

    def _note_applied(self, seq: int, received: float) -> None:
        with self._lock:
            sent = self._moves_sent.pop(seq, None)
            if sent is not None:
                self._latencies.append(received - sent)
            for older in [s for s in self._moves_sent if s < seq]:  # superseded, never applied
                del self._moves_sent[older]

    def _read_stderr(self) -> None:
        for line in iter(self.process.stdout.readline, b""):
            self._stderr.append(line.decode(errors="replace").rstrip("\n"))
        self.process.stdout.close()

    def _last_words(self) -> str:
        if not self.alive:
            self._stderr_thread.join(0.5)  # let the last lines of a dead engine arrive
        tail = self.stderr_tail(8)
        return f"; it said:\n{tail}" if tail else ""

    def _kill(self) -> None:
        self.process.kill()
        self.process.wait()
