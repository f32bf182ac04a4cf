"""The engine/app protocol: framing, latest-wins frames, ordered commands, bad input."""

import socket
import struct
import threading

import pytest

from aia_engine.protocol import (
    COMMAND_FIELDS,
    COMMANDS,
    ENGINE_MESSAGES,
    PROTOCOL_VERSION,
    Counts,
    Hello,
    MoveCommand,
    PauseCommand,
    RoundDone,
    Status,
    decode_message,
    MAX_DEPTH,
    MAX_INT_DIGITS,
    Frame,
    MessageReader,
    MessageWriter,
    ProtocolError,
    StreamError,
    decode_command,
    decode_json,
    decode_payload,
    encode_frame,
    encode_message,
    json_depth,
)


def test_message_and_frame_round_trip():
    msg = {"type": "status", "step": 3, "stages": [True, False]}
    assert decode_payload(encode_message(msg)[4:]) == msg
    frame = Frame("wrist", 2, 1, 7, bytes(range(6)))
    assert decode_payload(encode_frame(frame)[4:]) == frame


@pytest.mark.parametrize("payload", [b"Jnot json", b"J[1, 2]", b"X{}", b"F\x00\x00", b'F\x00\x00\x00\x02{}'])
def test_bad_payloads_raise_protocol_error(payload):
    with pytest.raises(ProtocolError):
        decode_payload(payload)


def test_frame_size_must_match():
    with pytest.raises(ProtocolError):
        encode_frame(Frame("scene", 4, 4, 0, b"short"))


def test_ordered_messages_all_arrive_and_frames_are_latest_wins():
    a, b = socket.socketpair()
    writer = MessageWriter(a)
    # Hold the writer back so frames pile up, then check only the newest per camera is sent.
    with writer._cond:
        for i in range(50):
            writer._ordered.append(encode_message({"type": "step", "i": i}))
        for i in range(20):
            writer._frames["wrist"] = encode_frame(Frame("wrist", 1, 1, i, b"\x00\x00\x00"))
        writer._cond.notify()
    writer.close()
    a.close()
    reader = MessageReader(b)
    received = []
    with pytest.raises(EOFError):
        while True:
            received.append(reader.read())
    steps = [m["i"] for m in received if isinstance(m, dict)]
    frames = [m.step for m in received if isinstance(m, Frame)]
    assert steps == list(range(50))
    assert frames == [19]


def test_reader_rejects_an_absurd_length():
    a, b = socket.socketpair()
    a.sendall(struct.pack(">I", 1 << 31))
    with pytest.raises(StreamError, match="cannot be read as frames"):
        MessageReader(b).read()


def frame(payload: bytes) -> bytes:
    return struct.pack(">I", len(payload)) + payload


def test_a_frame_over_the_readers_limit_or_empty_is_refused_whole_and_the_next_one_is_read():
    a, b = socket.socketpair()
    quit_ = encode_message({"type": "quit"})
    sender = threading.Thread(target=a.sendall, args=(frame(b"J" + b" " * 200) + frame(b"") + quit_,))
    sender.start()
    reader = MessageReader(b, max_length=100)
    with pytest.raises(ProtocolError, match="^a frame of 201 bytes, skipped; a frame here holds at most 100 bytes$"):
        reader.read()
    with pytest.raises(ProtocolError, match="^an empty frame"):
        reader.read()
    assert reader.read() == {"type": "quit"}
    sender.join()


@pytest.mark.parametrize("text, depth", [
    ("", 0), ("1", 0), ("[]", 1), ("{}", 1), ('[{"a": [1]}, []]', 3), ('"[[{"', 0),
    (r'"\"[" ', 0), (r'["\\", [1]]', 2), (r'{"a\"]": {"b": "}}"}}', 2), ("[" * 40, 40),
])
def test_json_depth_counts_brackets_outside_strings(text, depth):
    assert json_depth(text) == depth


def test_decode_json_bounds_nesting_and_integers_and_takes_only_utf8():
    assert decode_json(b"[" * MAX_DEPTH + b"]" * MAX_DEPTH) is not None
    with pytest.raises(ProtocolError, match=f"^JSON nested {MAX_DEPTH + 1} deep; a message is nested at most {MAX_DEPTH} deep$"):
        decode_json(b"[" * (MAX_DEPTH + 1) + b"]" * (MAX_DEPTH + 1))
    with pytest.raises(ProtocolError, match="^JSON nested 100000 deep"):  # no RecursionError
        decode_json(b"[" * 100_000)
    assert decode_json(b"-" + b"9" * MAX_INT_DIGITS) == -int("9" * MAX_INT_DIGITS)
    with pytest.raises(ProtocolError, match=f"^an integer of 5000 digits; a message's integers have at most {MAX_INT_DIGITS}$"):
        decode_json(b"1" * 5000)  # not Python's ValueError about int_max_str_digits
    assert decode_json("[1.5e3, \"é\"]".encode()) == [1500.0, "é"]
    with pytest.raises(ProtocolError, match="^a JSON message is UTF-8; this is not UTF-8 \\(invalid start byte at byte 1\\)$"):
        decode_json(b'"\xff"')
    with pytest.raises(ProtocolError, match="^a JSON message is UTF-8; this is not UTF-8"):
        decode_json("{}".encode("utf-16"))  # json.loads would guess the encoding of bytes
    with pytest.raises(ProtocolError, match="^not JSON"):
        decode_json(b"")


@pytest.mark.parametrize("payload, problem", [
    (b'J{"type": ["quit"]}', "a command's 'type' must be a string, not a list"),
    (b'J{"type": {"quit": 1}}', "a command's 'type' must be a string, not an object"),
    (b'J{"type": null}', "a command's 'type' must be a string, not null"),
    (b'J{"on": true}', "a command needs a 'type'"),
    (b"J[1]", "a command is a JSON object, not a list"),
    (b"Jtrue", "a command is a JSON object, not true"),
    (b'J{"type": "quit", "now": 1}', "quit has no field 'now'; it takes none besides 'type'"),
    (b'J{"type": "pause", "on": 1}', "pause's 'on' must be true or false, not 1"),
    (b'J{"type": "speed"}', "speed needs 'factor', a finite number"),
    (b'J{"type": "speed", "factor": true}', "speed's 'factor' must be a finite number, not True"),
    (b'J{"type": "speed", "factor": Infinity}', "speed's 'factor' must be a finite number, not inf"),
    (b'J{"type": "move", "dpos": [0, 0, "1"]}', "move's 'dpos' must be a list of 3 finite numbers, not [0, 0, '1']"),
    (b'J{"type": "move", "dpos": [0, 0, 0], "seq": 1.5}', "move's 'seq' must be a whole number, not 1.5"),
    (b"F\x00\x00\x00\x02{}", "a command is a JSON frame (kind 'J'), not kind 'F'"),
    (b"\xff", "a command is a JSON frame (kind 'J'), not kind '\xff'"),
])
def test_decode_command_names_what_makes_a_frame_no_command(payload, problem):
    with pytest.raises(ProtocolError) as refused:
        decode_command(payload)
    assert str(refused.value) == problem


def test_a_refusal_quotes_a_long_value_cut_short():
    with pytest.raises(ProtocolError) as refused:
        decode_command(b'J{"type": "' + b"q" * 10_000 + b'"}')
    assert str(refused.value).startswith("unknown command 'qqq") and len(str(refused.value)) < 200


def test_every_command_the_app_sends_is_accepted():
    commands = [{"type": kind} for kind in ("take_over", "release", "good", "bad", "abort", "quit")]
    commands += [{"type": "move", "dpos": [0.0, 0.01, 0.0], "dyaw": 0.0, "gripper": -1.0, "seq": 7},
                 {"type": "move", "dpos": [0, 0, 1]}, {"type": "pause", "on": False}, {"type": "pause"},
                 {"type": "speed", "factor": 0.5}]
    assert {c["type"] for c in commands} == set(COMMAND_FIELDS)
    for command in commands:
        typed = decode_command(encode_message(command)[4:])
        assert isinstance(typed, COMMANDS[command["type"]])
        assert decode_command(encode_message(typed)[4:]) == typed
    assert decode_command(encode_message(commands[7])[4:]) == MoveCommand((0.0, 0.0, 1.0))
    assert decode_command(encode_message(commands[9])[4:]) == PauseCommand(on=True)


HELLO = dict(type="hello", protocol=PROTOCOL_VERSION, session="/s", task="push_button",
             stage_names=["correct trajectory", "press"], max_steps=120, method="aia", teacher="keyboard",
             rounds=2, episodes_per_round=3, interactive=True, paced=True, control_hz=20, speed=1.0,
             deadman_s=0.25, move_step_m=0.009, yaw_step_rad=0.036, scene_camera=True)


def test_engine_messages_decode_typed_and_round_trip():
    hello = decode_message(HELLO)
    assert isinstance(hello, Hello) and hello.stage_names == ("correct trajectory", "press")
    assert hello.control_hz == 20.0 and isinstance(hello.control_hz, float)
    status = decode_message({"type": "status", "phase": "teaching", "round": 1, "step": 4, "stages": [True, False],
                             "counts": {"n_pos": 3, "n_neg": 1, "n_cor": 2, "f_cor": 0.5}})
    assert isinstance(status, Status) and status.counts == Counts(3, 1, 2, 0.5) and status.episode is None
    done = decode_message({"type": "round_done", "round": 1,
                           "record": {"round": 1, "success_rate": 0.5, "stage_rates": [1, 0.5]}})
    assert isinstance(done, RoundDone) and done.record.stage_rates == (1.0, 0.5)
    for message in (hello, status, done):
        assert decode_payload(encode_message(message)[4:]) == message.to_dict()
        assert decode_message(decode_payload(encode_message(message)[4:])) == message
    assert set(ENGINE_MESSAGES) == {"hello", "status", "step", "episode_done", "train_progress", "eval_progress",
                                    "round_done", "log", "error", "finished", "catalog"}


@pytest.mark.parametrize("message, problem", [
    ({"type": "launch"}, "unknown message 'launch'; the messages are catalog, episode_done, error, "
                         "eval_progress, finished, hello, log, round_done, status, step, train_progress"),
    ([1], "a message is a JSON object, not a list"),
    ({"phase": "demos"}, "a message needs a 'type'"),
    ({"type": 3}, "a message's 'type' must be a string, not a number"),
    ({**HELLO, "colour": "red"}, "hello has no field 'colour'; its fields are protocol, session, task, "
                                 "stage_names, max_steps, method, teacher, rounds, episodes_per_round, "
                                 "interactive, paced, control_hz, speed, deadman_s, move_step_m, yaw_step_rad, "
                                 "scene_camera"),
    ({k: v for k, v in HELLO.items() if k != "task"}, "hello needs 'task', a string"),
    ({**HELLO, "rounds": "2"}, "hello's 'rounds' must be a whole number, not '2'"),
    ({**HELLO, "stage_names": ["a", 1]}, "hello's 'stage_names' must be a list of strings, not ['a', 1]"),
    ({"type": "status", "phase": "dancing", "round": 0},
     "status's 'phase' must be one of 'starting', 'demos', 'training', 'evaluating', 'teaching', not 'dancing'"),
    ({"type": "status", "phase": "demos", "round": 0, "eta_s": float("nan")},
     "status's 'eta_s' must be a finite number or null, not nan"),
    ({"type": "step", "round": 1, "episode": 0, "step": 0, "source": "agent", "feedback": "great"},
     "step's 'feedback' must be one of 'good', 'bad', 'correction', 'idle', not 'great'"),
    ({"type": "episode_done", "round": 1, "episode": 0, "summary": {"success": True}},
     "episode_done's 'summary': EpisodeSummary needs 'length', a whole number"),
    ({"type": "log", "level": "shout", "text": "hi"}, "log's 'level' must be one of 'info', 'warning', 'error', not 'shout'"),
])
def test_decode_message_refuses_what_the_protocol_does_not_say(message, problem):
    with pytest.raises(ProtocolError) as refused:
        decode_message(message)
    assert str(refused.value) == problem


def test_a_reader_waiting_for_room_keeps_the_writers_backlog_bounded():
    a, b = socket.socketpair()
    writer = MessageWriter(a)
    backlog = []

    def produce():
        for i in range(200):
            writer.wait_for_room(4)
            with writer._cond:
                backlog.append(len(writer._ordered))
            writer.send({"type": "log", "i": i})

    producer = threading.Thread(target=produce)
    producer.start()
    reader = MessageReader(b)
    assert [reader.read()["i"] for _ in range(200)] == list(range(200))
    producer.join()
    assert max(backlog) < 4
    writer.close()


def test_a_writer_whose_peer_is_gone_says_so_and_waiting_for_room_ends():
    a, b = socket.socketpair()
    b.close()
    errors = []
    writer = MessageWriter(a, on_error=errors.append)
    for i in range(10):
        writer.send({"type": "log", "i": i})
    writer.wait_for_room(1)  # the writer failed: nothing will ever make room
    writer.close()
    assert isinstance(writer.error, OSError) and errors == [writer.error]
