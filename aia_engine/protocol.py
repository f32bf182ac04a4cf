"""Messages between the engine process and the terminal app (standard library only).

The two talk over a local stream (a Unix socket in a 0700 directory). Every message is one
frame: a 4-byte big-endian length, then a 1-byte kind, then the payload:

    kind J  a JSON object with a "type" field (status, events, commands: in order, never dropped)
    kind F  an image: 4-byte length of a JSON header, the header, then raw RGB bytes
            (height x width x 3, row-major); frames are "latest wins": a sender keeps only the
            newest per camera and a slow reader never builds a backlog

Every message is a typed dataclass here, its fields the JSON object's (besides "type").
Engine -> app (``ENGINE_MESSAGES``): hello, status, step, episode_done, train_progress,
eval_progress, round_done, log, error, finished, and catalog (what the engine process prints
for ``--catalog``: tasks, methods, teacher profiles and the session settings). App -> engine
(``COMMANDS``): take_over, release, move, good, bad, abort, pause, speed, quit. Each side
decodes what it reads with the same checks (``decode_message``, ``decode_command``): an unknown
type, a field the message does not have, a missing or mistyped field are refused with a
ProtocolError that names the problem, never acted on. The hello carries ``PROTOCOL_VERSION``.

The engine reads commands from a peer it does not trust: a command frame holds at most
``MAX_COMMAND`` bytes of UTF-8 JSON, nested at most ``MAX_DEPTH`` deep, with integers of at most
``MAX_INT_DIGITS`` digits, and ``decode_command`` checks its shape before anything acts on it. A
frame that breaks a rule is refused whole (``ProtocolError``) and the next frame is read as usual;
only a length no frame can have (``StreamError``) means the stream cannot be followed any further.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
import socket
import struct
import threading
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Literal

PROTOCOL_VERSION = 2  # 2: typed messages, the catalog, the key rates in the hello
MAX_MESSAGE = 64 * 1024 * 1024  # any frame (an image is the largest)
MAX_COMMAND = 64 * 1024  # an app -> engine frame; a command is a few hundred bytes
MAX_DEPTH = 32  # of JSON arrays and objects; a message nests a few levels
MAX_INT_DIGITS = 20  # of a JSON integer (a 64-bit integer has at most 20); far below Python's 4300

class ProtocolError(Exception):
    """A message that breaks the protocol; the message says which rule."""


class StreamError(ProtocolError):
    """Bytes that cannot be frames of the protocol: the stream cannot be followed any further."""


def is_finite_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


# -- what a field may hold --------------------------------------------------------------------


@dataclass(frozen=True)
class FieldKind:
    """What a message's field may hold; ``convert`` makes the checked JSON value the field's
    Python value (a list a tuple, an object its dataclass)."""

    description: str
    accepts: Callable[[object], bool]
    convert: Callable[[object], object] = lambda value: value


NUMBER = FieldKind("a finite number", is_finite_number, float)
WHOLE_NUMBER = FieldKind("a whole number", lambda v: isinstance(v, int) and not isinstance(v, bool))
FLAG = FieldKind("true or false", lambda v: isinstance(v, bool))
TEXT = FieldKind("a string", lambda v: isinstance(v, str))
VECTOR3 = FieldKind("a list of 3 finite numbers",
                    lambda v: isinstance(v, list) and len(v) == 3 and all(map(is_finite_number, v)),
                    lambda v: tuple(float(x) for x in v))


def optional(kind: FieldKind) -> FieldKind:
    return FieldKind(f"{kind.description} or null", lambda v: v is None or kind.accepts(v),
                     lambda v: None if v is None else kind.convert(v))


def list_of(kind: FieldKind) -> FieldKind:
    return FieldKind(f"a list of {_plural(kind.description)}",
                     lambda v: isinstance(v, list) and all(map(kind.accepts, v)),
                     lambda v: tuple(kind.convert(x) for x in v))


def mapping_of(kind: FieldKind) -> FieldKind:
    return FieldKind(f"an object of {_plural(kind.description)}",
                     lambda v: isinstance(v, dict) and all(map(kind.accepts, v.values())),
                     lambda v: {str(k): kind.convert(x) for k, x in v.items()})


def record_of(cls: type) -> FieldKind:
    """A nested object with the fields of the dataclass ``cls``, checked as a message is."""
    return FieldKind(f"an object of {cls.__name__}", lambda v: isinstance(v, dict),
                     lambda v: _build(cls, v, cls.__name__, "these"))


def _plural(description: str) -> str:
    for article in ("a ", "an "):
        if description.startswith(article):
            return description[len(article):].replace("number", "numbers").replace("string", "strings") \
                .replace("object", "objects")
    return description


def kind_of(hint) -> FieldKind:
    """The FieldKind of a type annotation: int, float, bool, str, a dataclass, a Literal of strings, ``X | None``,
    ``tuple[X, ...]``, ``tuple[float, float, float]`` and ``dict[str, X]``."""
    simple = {int: WHOLE_NUMBER, float: NUMBER, bool: FLAG, str: TEXT}
    if hint in simple:
        return simple[hint]
    if dataclasses.is_dataclass(hint):
        return record_of(hint)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Literal:
        return FieldKind(f"one of {', '.join(map(repr, args))}", lambda v: isinstance(v, str) and v in args)
    if origin in (types.UnionType, typing.Union) and type(None) in args:
        (inner,) = [a for a in args if a is not type(None)]
        return optional(kind_of(inner))
    if origin is tuple and args == (float, float, float):
        return VECTOR3
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return list_of(kind_of(args[0]))
    if origin is dict and args[0] is str:
        return mapping_of(kind_of(args[1]))
    raise TypeError(f"no field kind for {hint!r}")


@dataclass(frozen=True)
class Field:
    kind: FieldKind
    required: bool = False


@functools.cache
def message_fields(cls: type) -> dict[str, Field]:
    """The fields of a message (or nested record) dataclass, with their kinds."""
    hints = typing.get_type_hints(cls)
    return {
        f.name: Field(kind_of(hints[f.name]),
                      f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING)
        for f in dataclasses.fields(cls)
    }


class Message:
    """A typed message; ``type`` is its name on the wire."""

    type: ClassVar[str]

    def to_dict(self) -> dict:
        """The message as its JSON object: nested records as objects, tuples as lists."""
        return {"type": self.type, **_json_shaped(dataclasses.asdict(self))}


def _json_shaped(value):
    if isinstance(value, dict):
        return {k: _json_shaped(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_shaped(v) for v in value]
    return value


# -- engine -> app ----------------------------------------------------------------------------


Phase = Literal["starting", "demos", "training", "evaluating", "teaching"]
StepSource = Literal["agent", "teacher"]  # aia_engine.data.labels.Source, by name
StepFeedback = Literal["good", "bad", "correction", "idle"]  # aia_engine.data.labels.Feedback


@dataclass(frozen=True)
class Counts:
    """Feedback so far: positive and negative marks, correction steps, and their ratio."""

    n_pos: int = 0
    n_neg: int = 0
    n_cor: int = 0
    f_cor: float | None = None


@dataclass(frozen=True)
class Hello(Message):
    """The engine's first message: the session it runs and how it runs it."""

    type: ClassVar[str] = "hello"
    protocol: int
    session: str
    task: str
    stage_names: tuple[str, ...]
    max_steps: int
    method: str
    teacher: str
    rounds: int
    episodes_per_round: int
    interactive: bool  # the operator at the keyboard teaches
    paced: bool
    control_hz: float
    speed: float
    deadman_s: float  # how long a motion key's move holds
    move_step_m: float  # a held motion key's step, and its turn (the keyboard teacher's rates)
    yaw_step_rad: float
    scene_camera: bool


@dataclass(frozen=True)
class Status(Message):
    """Where the session is: its phase's progress, and during an episode its live figures
    (the episode fields are None between episodes)."""

    type: ClassVar[str] = "status"
    phase: Phase
    round: int
    total: int = 0
    done: int = 0
    fraction: float | None = None
    eta_s: float | None = None  # always None while teaching: the operator's pace decides
    elapsed_s: float = 0.0
    paused: bool = False
    speed: float = 1.0
    episode: int | None = None
    step: int | None = None
    source: StepSource | None = None
    feedback: StepFeedback | None = None
    control: Literal["agent", "operator"] | None = None
    interventions: int | None = None
    stages: tuple[bool, ...] | None = None
    success: bool | None = None
    applied_move: int | None = None  # the seq of the move this step applied
    gripper: float | None = None  # the commanded grip, so a take-over keeps the agent's
    episode_counts: Counts | None = None
    counts: Counts | None = None  # the session's so far
    alpha: float | None = None


@dataclass(frozen=True)
class Step(Message):
    type: ClassVar[str] = "step"
    round: int
    episode: int
    step: int
    source: StepSource
    feedback: StepFeedback


@dataclass(frozen=True)
class EpisodeSummary:
    """What the journal keeps of a saved episode (aia_engine.teach.loop.episode_summary)."""

    success: bool
    length: int
    stages: tuple[int, ...]
    interventions: int
    seed: int = 0
    n_pos: int = 0
    n_neg: int = 0
    n_cor: int = 0
    f_cor: float | None = None


@dataclass(frozen=True)
class EpisodeDone(Message):
    type: ClassVar[str] = "episode_done"
    round: int
    episode: int
    summary: EpisodeSummary


@dataclass(frozen=True)
class TrainProgress(Message):
    type: ClassVar[str] = "train_progress"
    round: int
    epoch: int
    epochs: int
    loss: float
    val_loss: float | None = None
    done: int = 0
    total: int = 0
    fraction: float | None = None
    eta_s: float | None = None
    elapsed_s: float = 0.0


@dataclass(frozen=True)
class EvalProgress(Message):
    type: ClassVar[str] = "eval_progress"
    round: int
    done: int
    total: int
    fraction: float | None = None
    eta_s: float | None = None
    elapsed_s: float = 0.0


@dataclass(frozen=True)
class RoundRecord:
    """A round's figures (aia_engine.teach.report.round_record)."""

    round: int
    success_rate: float | None
    stage_rates: tuple[float, ...]
    stage_names: tuple[str, ...] = ()
    interval95: tuple[float, ...] = ()
    eval_episodes: int = 0
    mean_length: float | None = None
    counts: Counts = Counts()
    f_cor: float | None = None
    alpha: float = 1.0
    interventions_per_episode: float = 0.0
    teaching_success: float | None = None
    train_seconds: float = 0.0
    eval_seconds: float = 0.0


@dataclass(frozen=True)
class RoundDone(Message):
    type: ClassVar[str] = "round_done"
    round: int
    record: RoundRecord




@dataclass(frozen=True)
class Log(Message):
    """A line for the operator; a warning answers a command the engine cannot use, an error a
    malformed one (or, made by the app's client, a message from the engine it refused)."""

    type: ClassVar[str] = "log"
    level: Literal["info", "warning", "error"]
    text: str


@dataclass(frozen=True)
class Error(Message):
    """The session failed; the engine exits with status 1."""

    type: ClassVar[str] = "error"
    message: str


@dataclass(frozen=True)
class Finished(Message):
    type: ClassVar[str] = "finished"
    session: str
    complete: bool  # false when stopped early
    reason: str


@dataclass(frozen=True)
class TaskInfo:
    description: str
    stages: tuple[str, ...]


@dataclass(frozen=True)
class SettingInfo:
    """One whole-number session setting as a form shows it (from SessionSpec's schema)."""

    name: str  # the field of session.json
    label: str
    option: str  # the command-line option that sets it
    default: int
    low: int
    high: int
    help: str
    start_default: int | None = None  # the start screen's default, where it is not ``default``


@dataclass(frozen=True)
class Catalog(Message):
    """What a new session can be made of, as the engine knows it: tasks (with their stages),
    methods and simulated teacher profiles (name -> description), and the session settings."""

    type: ClassVar[str] = "catalog"
    tasks: dict[str, TaskInfo]
    methods: dict[str, str]
    profiles: dict[str, str]
    settings: tuple[SettingInfo, ...] = ()
    protocol: int = PROTOCOL_VERSION

    def setting(self, name: str) -> SettingInfo | None:
        return next((s for s in self.settings if s.name == name), None)


ENGINE_MESSAGES: dict[str, type[Message]] = {
    cls.type: cls for cls in (Hello, Status, Step, EpisodeDone, TrainProgress, EvalProgress,
                              RoundDone, Log, Error, Finished, Catalog)
}
ENGINE_TYPES = frozenset(ENGINE_MESSAGES)


# -- app -> engine ----------------------------------------------------------------------------


@dataclass(frozen=True)
class TakeOverCommand(Message):
    type: ClassVar[str] = "take_over"


@dataclass(frozen=True)
class ReleaseCommand(Message):
    type: ClassVar[str] = "release"


@dataclass(frozen=True)
class GoodCommand(Message):
    type: ClassVar[str] = "good"


@dataclass(frozen=True)
class BadCommand(Message):
    type: ClassVar[str] = "bad"


@dataclass(frozen=True)
class AbortCommand(Message):
    type: ClassVar[str] = "abort"


@dataclass(frozen=True)
class QuitCommand(Message):
    type: ClassVar[str] = "quit"


@dataclass(frozen=True)
class MoveCommand(Message):
    """Latch an end-effector motion (metres and radians per step; gripper >= 0 open, < 0 close);
    ``seq`` is echoed as ``applied_move`` in the status of the step that applied it."""

    type: ClassVar[str] = "move"
    dpos: tuple[float, float, float]
    dyaw: float = 0.0
    gripper: float = 1.0
    seq: int = 0


@dataclass(frozen=True)
class PauseCommand(Message):
    type: ClassVar[str] = "pause"
    on: bool = True


SPEED_RANGE = (0.05, 1.0)  # slow motion only: 1.0 is real time


def speed_problem(value) -> str | None:
    """Why ``value`` is no speed factor, or None."""
    lo, hi = SPEED_RANGE
    if not is_finite_number(value) or not lo <= value <= hi:
        return f"speed must be a number from {lo} to {hi}, got {value!r}"
    return None


@dataclass(frozen=True)
class SpeedCommand(Message):
    type: ClassVar[str] = "speed"
    factor: float


COMMANDS: dict[str, type[Message]] = {
    cls.type: cls for cls in (TakeOverCommand, ReleaseCommand, GoodCommand, BadCommand,
                              AbortCommand, QuitCommand, MoveCommand, PauseCommand, SpeedCommand)
}
# Each command's fields besides "type"; a command with any other field is refused.
COMMAND_FIELDS: dict[str, dict[str, Field]] = {kind: message_fields(cls) for kind, cls in COMMANDS.items()}
COMMAND_TYPES = frozenset(COMMAND_FIELDS)


@dataclass(frozen=True)
class Frame:
    camera: str  # "wrist" or "scene"
    width: int
    height: int
    step: int
    rgb: bytes  # height * width * 3 bytes


def encode_message(message: Message | dict) -> bytes:
    if isinstance(message, Message):
        message = message.to_dict()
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


def decode_command(payload: bytes) -> Message:
    """An app -> engine command: a JSON object whose type and fields ``COMMAND_FIELDS`` allows."""
    kind = payload[:1]
    if kind != b"J":
        shown = repr(kind.decode("latin-1")) if kind else "none"
        raise ProtocolError(f"a command is a JSON frame (kind 'J'), not kind {shown}")
    return command_from(decode_json(payload[1:]))


def command_from(message) -> Message:
    """The typed command of the JSON value ``message``; ProtocolError names what makes it none."""
    return _typed(message, COMMANDS, "command")


def check_command(message) -> None:
    """Raise ProtocolError naming what makes ``message`` no command of ``COMMAND_FIELDS``."""
    command_from(message)


def decode_message(message) -> Message:
    """The typed engine -> app message of the JSON value ``message`` (of ``ENGINE_MESSAGES``);
    ProtocolError names what makes it none."""
    return _typed(message, ENGINE_MESSAGES, "message")


def _typed(message, known: dict[str, type[Message]], noun: str) -> Message:
    if not isinstance(message, dict):
        raise ProtocolError(f"a {noun} is a JSON object, not {_json_kind(message)}")
    if "type" not in message:
        raise ProtocolError(f"a {noun} needs a 'type'")
    kind = message["type"]
    if not isinstance(kind, str):
        raise ProtocolError(f"a {noun}'s 'type' must be a string, not {_json_kind(kind)}")
    if kind not in known:
        raise ProtocolError(f"unknown {noun} {_brief(kind)}; the {noun}s are {', '.join(sorted(known))}")
    return _build(known[kind], {k: v for k, v in message.items() if k != "type"}, kind, "'type'")


def _build(cls: type, values: dict, name: str, besides: str):
    """``cls`` made of the JSON object ``values``, each field checked against its kind."""
    fields = message_fields(cls)
    unknown = [key for key in values if key not in fields]
    if unknown:
        known = f"its fields are {', '.join(fields)}" if fields else f"it takes none besides {besides}"
        raise ProtocolError(f"{name} has no field {_brief(unknown[0])}; {known}")
    checked = {}
    for key, field in fields.items():
        if key not in values:
            if field.required:
                raise ProtocolError(f"{name} needs {key!r}, {field.kind.description}")
        elif not field.kind.accepts(values[key]):
            raise ProtocolError(f"{name}'s {key!r} must be {field.kind.description}, "
                                f"not {_brief(values[key])}")
        else:
            try:
                checked[key] = field.kind.convert(values[key])
            except ProtocolError as exc:  # in a nested record: say where
                raise ProtocolError(f"{name}'s {key!r}: {exc}") from None
    return cls(**checked)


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
