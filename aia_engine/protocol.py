"""Messages between the engine process and the terminal app (standard library only).

The two talk over a local stream (a Unix socket in a 0700 directory). Every message is one
frame: a 4-byte big-endian length, then a 1-byte kind, then the payload:

    kind J  a JSON object with a "type" field (status, events, commands: in order, never dropped)
    kind F  an image: 4-byte length of a JSON header, the header, then raw RGB bytes
            (height x width x 3, row-major); frames are "latest wins": a sender keeps only the
            newest per camera and a slow reader never builds a backlog

Message types, engine -> app: hello, status, step, episode_done, train_progress,
eval_progress, round_done, log, error, finished. App -> engine: take_over, release, move, good,
bad, abort, pause, speed, quit, with the fields of ``COMMAND_FIELDS`` and no others.

The engine reads commands from a peer it does not trust: a command frame holds at most
``MAX_COMMAND`` bytes of UTF-8 JSON, nested at most ``MAX_DEPTH`` deep, with integers of at most
``MAX_INT_DIGITS`` digits, and ``decode_command`` checks its shape before anything acts on it. A
frame that breaks a rule is refused whole (``ProtocolError``) and the next frame is read as usual;
only a length no frame can have (``StreamError``) means the stream cannot be followed any further.
"""

from __future__ import annotations

import json
import math
import re
import socket
import struct
import threading
from collections.abc import Callable
from dataclasses import dataclass

PROTOCOL_VERSION = 1
MAX_MESSAGE = 64 * 1024 * 1024  # any frame (an image is the largest)
MAX_COMMAND = 64 * 1024  # an app -> engine frame; a command is a few hundred bytes
MAX_DEPTH = 32  # of JSON arrays and objects; a message nests a few levels
MAX_INT_DIGITS = 20  # of a JSON integer (a 64-bit integer has at most 20); far below Python's 4300

ENGINE_TYPES = frozenset(
    {"hello", "status", "step", "episode_done", "train_progress", "eval_progress", "round_done",
     "log", "error", "finished"}
)


class ProtocolError(Exception):
    """A message that breaks the protocol; the message says which rule."""


class StreamError(ProtocolError):
    """Bytes that cannot be frames of the protocol: the stream cannot be followed any further."""


def is_finite_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class FieldKind:
    """What a command's field may hold."""

    description: str
    accepts: Callable[[object], bool]


NUMBER = FieldKind("a finite number", is_finite_number)
WHOLE_NUMBER = FieldKind("a whole number", lambda v: isinstance(v, int) and not isinstance(v, bool))
FLAG = FieldKind("true or false", lambda v: isinstance(v, bool))
VECTOR3 = FieldKind("a list of 3 finite numbers",
                    lambda v: isinstance(v, list) and len(v) == 3 and all(map(is_finite_number, v)))


@dataclass(frozen=True)
class Field:
    kind: FieldKind
    required: bool = False


# Each command's fields besides "type"; a command with any other field is refused.
COMMAND_FIELDS: dict[str, dict[str, Field]] = {
    "take_over": {}, "release": {}, "good": {}, "bad": {}, "abort": {}, "quit": {},
    "move": {"dpos": Field(VECTOR3, required=True), "dyaw": Field(NUMBER), "gripper": Field(NUMBER),
             "seq": Field(WHOLE_NUMBER)},
    "pause": {"on": Field(FLAG)},
    "speed": {"factor": Field(NUMBER, required=True)},
}
COMMAND_TYPES = frozenset(COMMAND_FIELDS)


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
        message = decode_json(body)
        if not isinstance(message, dict) or "type" not in message:
            raise ProtocolError("a JSON message must be an object with a 'type'")
        return message
    if kind == b"F":
        if len(body) < 4:
            raise ProtocolError("truncated frame header")
        (n,) = struct.unpack(">I", body[:4])
        header = decode_json(body[4 : 4 + n])
        try:
            frame = Frame(header["camera"], int(header["width"]), int(header["height"]),
                          int(header["step"]), bytes(body[4 + n :]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ProtocolError(f"bad frame header: {exc!r}") from None
        if len(frame.rgb) != frame.width * frame.height * 3 or min(frame.width, frame.height) < 0:
            raise ProtocolError("frame size does not match its header")
        return frame
    raise ProtocolError(f"unknown message kind {kind!r}")


def decode_command(payload: bytes) -> dict:
    """An app -> engine command: a JSON object whose type and fields ``COMMAND_FIELDS`` allows."""
    kind = payload[:1]
    if kind != b"J":
        shown = repr(kind.decode("latin-1")) if kind else "none"
        raise ProtocolError(f"a command is a JSON frame (kind 'J'), not kind {shown}")
    message = decode_json(payload[1:])
    check_command(message)
    return message


def check_command(message) -> None:
    """Raise ProtocolError naming what makes ``message`` no command of ``COMMAND_FIELDS``."""
    if not isinstance(message, dict):
        raise ProtocolError(f"a command is a JSON object, not {_json_kind(message)}")
    if "type" not in message:
        raise ProtocolError("a command needs a 'type'")
    kind = message["type"]
    if not isinstance(kind, str):
        raise ProtocolError(f"a command's 'type' must be a string, not {_json_kind(kind)}")
    if kind not in COMMAND_FIELDS:
        commands = ", ".join(sorted(COMMAND_FIELDS))
        raise ProtocolError(f"unknown command {_brief(kind)}; the commands are {commands}")
    fields = COMMAND_FIELDS[kind]
    unknown = [name for name in message if name != "type" and name not in fields]
    if unknown:
        known = f"its fields are {', '.join(fields)}" if fields else "it takes none besides 'type'"
        raise ProtocolError(f"{kind} has no field {_brief(unknown[0])}; {known}")
    for name, field in fields.items():
        if name not in message:
            if field.required:
                raise ProtocolError(f"{kind} needs {name!r}, {field.kind.description}")
        elif not field.kind.accepts(message[name]):
            raise ProtocolError(f"{kind}'s {name!r} must be {field.kind.description}, "
                                f"not {_brief(message[name])}")


def decode_json(body: bytes):
    """UTF-8 JSON within ``MAX_DEPTH`` and ``MAX_INT_DIGITS``; any other input is a ProtocolError."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProtocolError(f"a JSON message is UTF-8; this is not UTF-8 "
                            f"({exc.reason} at byte {exc.start})") from None
    depth = json_depth(text)
    if depth > MAX_DEPTH:
        raise ProtocolError(f"JSON nested {depth} deep; a message is nested at most {MAX_DEPTH} deep")
    try:
        return json.loads(text, parse_int=_bounded_int)
    except json.JSONDecodeError as exc:
        raise ProtocolError(f"not JSON: {exc}") from None


_JSON_STRUCTURE = re.compile(r'[\[\]{}"\\]')


def json_depth(text: str) -> int:
    """How deep the arrays and objects of the JSON ``text`` nest (brackets in strings do not
    count). Checked before parsing: Python's parser recurses once per level."""
    depth = deepest = 0
    in_string = False
    escaped_at = -1
    for match in _JSON_STRUCTURE.finditer(text):
        at, char = match.start(), match.group()
        if at == escaped_at:
            continue
        if in_string:
            if char == "\\":
                escaped_at = at + 1
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def _bounded_int(literal: str) -> int:
    digits = len(literal.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise ProtocolError(f"an integer of {digits} digits; "
                            f"a message's integers have at most {MAX_INT_DIGITS}")
    return int(literal)


def _json_kind(value) -> str:
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, (int, float)):
        return "a number"
    return {str: "a string", list: "a list", dict: "an object"}.get(type(value), type(value).__name__)


def _brief(value, limit: int = 40) -> str:
    """``repr(value)``, cut to ``limit`` characters: a reply quotes a problem, not a whole frame."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class MessageReader:
    """Reads whole messages from a socket (blocking).

    A frame longer than ``max_length`` (but not longer than any frame can be) is read past and
    refused, so the frame after it is read as usual; a length beyond ``MAX_MESSAGE`` is a
    ``StreamError``.
    """

    def __init__(self, sock: socket.socket, max_length: int = MAX_MESSAGE) -> None:
        self.sock = sock
        self.max_length = max_length

    def _exactly(self, n: int) -> bytes:
        chunks, got = [], 0
        while got < n:
            chunk = self.sock.recv(min(n - got, 1 << 20))
            if not chunk:
                raise EOFError("the other side closed the connection")
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)

    def _skip(self, n: int) -> None:
        while n:
            n -= len(self._exactly(min(n, 1 << 20)))

    def read_payload(self) -> bytes:
        """The next frame's payload (its kind byte first)."""
        (n,) = struct.unpack(">I", self._exactly(4))
        if n > MAX_MESSAGE:
            raise StreamError(f"a frame length of {n} bytes, over the {MAX_MESSAGE} any frame may "
                              "have: these bytes cannot be read as frames (each starts with its "
                              "4-byte length)")
        if n > self.max_length:
            self._skip(n)
            raise ProtocolError(f"a frame of {n} bytes, skipped; "
                                f"a frame here holds at most {self.max_length} bytes")
        if n == 0:
            raise ProtocolError("an empty frame; a frame holds a kind byte, then its payload")
        return self._exactly(n)

    def read(self) -> dict | Frame:
        return decode_payload(self.read_payload())


class MessageWriter:
    """Sends messages from one thread: ordered messages first, then the newest frame per camera.

    ``send`` never drops a message; ``send_frame`` replaces any frame of the same camera that
    has not gone out yet (latest wins). ``on_error`` is called (in the writer's thread) with the
    socket error that ended the sending: nobody hears this side any more.
    """

    def __init__(self, sock: socket.socket,
                 on_error: Callable[[OSError], None] | None = None) -> None:
        self.sock = sock
        self.on_error = on_error
        self._ordered: list[bytes] = []
        self._frames: dict[str, bytes] = {}
        self._cond = threading.Condition()
        self._closed = False
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="protocol-writer", daemon=True)
        self._thread.start()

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

    def wait_for_room(self, limit: int) -> None:
        """Wait until fewer than ``limit`` ordered messages wait to go out, or the writer has
        stopped: a reader that answers every message it reads calls this first, so a peer that
        sends without reading is held back by its own socket instead of growing this queue."""
        with self._cond:
            while len(self._ordered) >= limit and self.error is None and self._thread.is_alive():
                self._cond.wait(1.0)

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
                        self._cond.notify_all()  # room for a reader in wait_for_room
                    elif self._frames:
                        _, data = self._frames.popitem()
                    else:
                        return  # closed and drained
                self.sock.sendall(data)
        except OSError as exc:
            with self._cond:
                self.error = exc
                self._cond.notify_all()
            if self.on_error is not None:
                self.on_error(exc)
