"""Messages between the engine process and the terminal app (standard library only).

The two talk over a local stream (a Unix socket in a 0700 directory). Every message is one
frame: a 4-byte big-endian length, then a 1-byte kind, then the payload:

    kind J  a JSON object with a "type" field (status, events, commands: in order, never dropped)
    kind F  an image: 4-byte length of a JSON header, the header, then raw RGB bytes
            (height x width x 3, row-major); frames are "latest wins": a sender keeps only the
            newest per camera and a slow reader never builds a backlog

Message types, engine -> app: hello, status, step, episode_done, train_progress,
eval_progress, round_done, log, error, finished. App -> engine: take_over, release, move, good,
bad, abort, pause, speed, quit.
"""

from __future__ import annotations

import json
import socket
import struct
import threading
from dataclasses import dataclass

PROTOCOL_VERSION = 1
MAX_MESSAGE = 64 * 1024 * 1024

ENGINE_TYPES = frozenset(
    {"hello", "status", "step", "episode_done", "train_progress", "eval_progress", "round_done",
     "log", "error", "finished"}
)
COMMAND_TYPES = frozenset({"take_over", "release", "move", "good", "bad", "abort", "pause", "speed", "quit"})


class ProtocolError(Exception):
    pass


@dataclass(frozen=True)
class Frame:
    camera: str  # "wrist" or "scene"
    width: int
    height: int
    step: int
    rgb: bytes  # height * width * 3 bytes


def encode_message(message: dict) -> bytes:
    if "type" not in message:
        raise ProtocolError("a message needs a 'type'")
    payload = b"J" + json.dumps(message, separators=(",", ":")).encode()
    return struct.pack(">I", len(payload)) + payload


def encode_frame(frame: Frame) -> bytes:
    if len(frame.rgb) != frame.width * frame.height * 3:
        raise ProtocolError(f"frame of {len(frame.rgb)} bytes is not {frame.width}x{frame.height}x3")
    header = json.dumps(
        {"camera": frame.camera, "width": frame.width, "height": frame.height, "step": frame.step}
    ).encode()
    payload = b"F" + struct.pack(">I", len(header)) + header + frame.rgb
    return struct.pack(">I", len(payload)) + payload


def decode_payload(payload: bytes) -> dict | Frame:
    kind, body = payload[:1], payload[1:]
    if kind == b"J":
        try:
            message = json.loads(body)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ProtocolError(f"bad JSON message: {exc}") from None
        if not isinstance(message, dict) or "type" not in message:
            raise ProtocolError("a JSON message must be an object with a 'type'")
        return message
    if kind == b"F":
        if len(body) < 4:
            raise ProtocolError("truncated frame header")
        (n,) = struct.unpack(">I", body[:4])
        try:
            header = json.loads(body[4 : 4 + n])
            frame = Frame(header["camera"], int(header["width"]), int(header["height"]),
                          int(header["step"]), bytes(body[4 + n :]))
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as exc:
            raise ProtocolError(f"bad frame header: {exc}") from None
        if len(frame.rgb) != frame.width * frame.height * 3:
            raise ProtocolError("frame size does not match its header")
        return frame
    raise ProtocolError(f"unknown message kind {kind!r}")


class MessageReader:
    """Reads whole messages from a socket (blocking)."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock

    def _exactly(self, n: int) -> bytes:
        chunks, got = [], 0
        while got < n:
            chunk = self.sock.recv(min(n - got, 1 << 20))
            if not chunk:
                raise EOFError("the other side closed the connection")
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)

    def read(self) -> dict | Frame:
        (n,) = struct.unpack(">I", self._exactly(4))
        if n == 0 or n > MAX_MESSAGE:
            raise ProtocolError(f"message length {n} out of range")
        return decode_payload(self._exactly(n))


class MessageWriter:
    """Sends messages from one thread: ordered messages first, then the newest frame per camera.

    ``send`` never drops a message; ``send_frame`` replaces any frame of the same camera that
    has not gone out yet (latest wins).
    """

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self._ordered: list[bytes] = []
        self._frames: dict[str, bytes] = {}
        self._cond = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="protocol-writer", daemon=True)
        self._thread.start()
        self.error: BaseException | None = None

    def send(self, message: dict) -> None:
        data = encode_message(message)
        with self._cond:
            self._ordered.append(data)
            self._cond.notify()

    def send_frame(self, frame: Frame) -> None:
        data = encode_frame(frame)
        with self._cond:
            self._frames[frame.camera] = data
            self._cond.notify()

    def close(self, timeout: float = 2.0) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join(timeout)

    def _run(self) -> None:
        try:
            while True:
                with self._cond:
                    while not (self._ordered or self._frames or self._closed):
                        self._cond.wait()
                    if self._ordered:
                        data = self._ordered.pop(0)
                    elif self._frames:
                        _, data = self._frames.popitem()
                    else:
                        return  # closed and drained
                self.sock.sendall(data)
        except OSError as exc:
            self.error = exc
