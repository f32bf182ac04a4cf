"""A real engine process against hostile command frames.

Every malformed frame gets an error reply (a ``log`` with level ``error`` that names the problem)
and the session stays controllable: a following ``pause`` and ``quit`` still work. A connection
that is lost, after a malformed frame too, stops the engine at its next safe point, with the
session on disk intact (``aia doctor`` healthy). Waits are bounded by generous deadlines; nothing
here asserts how long anything took.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import threading
import time

import pytest

from aia_engine.cli import main
from aia_engine.data.session import Session
from aia_tui.client import EngineClient

pytestmark = pytest.mark.usefixtures("shared_work_cache")  # round 0 once per module

# Long enough that the engine never finishes by itself while a test talks to it: the first pause
# holds it at the first teaching step until a quit or a lost connection stops it.
SESSION = dict(task="push_button", method="aia", rounds=2, episodes_per_round=2, demos=1,
               eval_episodes=1, workers=1, pretrain_updates=1, finetune_epochs=1,
               teacher="keyboard")
DEADLINE_S = 60.0


def frame(payload: bytes) -> bytes:
    """One frame of the protocol around ``payload`` (kind byte first)."""
    return struct.pack(">I", len(payload)) + payload


def json_frame(text: str | bytes) -> bytes:
    return frame(b"J" + (text.encode() if isinstance(text, str) else text))


DEEP_100K = "[" * 100_000 + "]" * 100_000
DEEP_10K = "[" * 10_000 + "]" * 10_000

# (what, the raw frame, a fragment of the error reply that names the problem)
MALFORMED = [
    ("type is a list", json_frame('{"type": ["quit"]}'), "'type' must be a string"),
    ("type is an object", json_frame('{"type": {"quit": true}}'), "'type' must be a string"),
    ("type is missing", json_frame('{"on": true}'), "needs a 'type'"),
    ("an unknown command", json_frame('{"type": "launch"}'), "unknown command 'launch'"),
    ("nested 100,000 deep", json_frame(DEEP_100K), "at most 65536 bytes"),
    ("nested 10,000 deep", json_frame(DEEP_10K), "nested 10000 deep"),
    ("a 5,000-digit integer", json_frame('{"type": "speed", "factor": ' + "7" * 5000 + "}"),
     "an integer of 5000 digits"),
    ("not UTF-8", json_frame(b'{"type": "quit\xff"}'), "not UTF-8"),
    ("UTF-16", json_frame('{"type": "quit"}'.encode("utf-16")), "not UTF-8"),
    ("not JSON", json_frame("quit please"), "not JSON"),
    ("a JSON list", json_frame('["quit"]'), "a JSON object, not a list"),
    ("a JSON string", json_frame('"quit"'), "a JSON object, not a string"),
    ("a JSON number", json_frame("5"), "a JSON object, not a number"),
    ("a field of the wrong type", json_frame('{"type": "pause", "on": "yes"}'),
     "pause's 'on' must be true or false"),
    ("a move of 2 numbers", json_frame('{"type": "move", "dpos": [0, 0]}'),
     "move's 'dpos' must be a list of 3 finite numbers"),
    ("NaN speed", json_frame('{"type": "speed", "factor": NaN}'), "a finite number"),
    ("a field no command has", json_frame('{"type": "quit", "now": 1}'), "quit has no field 'now'"),
    ("a missing field", json_frame('{"type": "speed"}'), "speed needs 'factor'"),
    ("an image frame", frame(b"F\x00\x00\x00\x02{}"), "kind 'F'"),
    ("an unknown kind", frame(b"X{}"), "kind 'X'"),
    ("an empty frame", frame(b""), "an empty frame"),
    ("a 1 MiB frame", frame(b"J" + b" " * (1 << 20)), "at most 65536 bytes"),
]


class Talk:
    """Pumps an engine client's ordered messages (frames are left to pile up: latest wins)."""

    def __init__(self, client: EngineClient) -> None:
        self.client = client
        self.messages: list[dict] = []

    def until(self, predicate, what: str) -> dict:
        deadline = time.monotonic() + DEADLINE_S
        while time.monotonic() < deadline:
            message = self.client.next_message(0.1)
            if message is None:
                assert self.client.alive, f"the engine exited before {what}:\n{self.client.stderr_tail()}"
                continue
            self.messages.append(message)
            assert message.type != "error", message
            if predicate(message):
                return message
        raise AssertionError(f"no {what} within {DEADLINE_S:.0f} s; "
                             f"the engine said:\n{self.client.stderr_tail()}")

    def refusal(self) -> str:
        reply = self.until(lambda m: m.type == "log" and m.level == "error", "an error reply")
        return reply.text

    def paused(self, on: bool) -> None:
        self.until(lambda m: m.type == "status" and m.paused is on, f"status paused={on}")


def start(tmp_path) -> tuple[EngineClient, Talk, str]:
    """An engine held by a pause at the first step of teaching, with round 0 saved."""
    client = EngineClient.start_new(**SESSION, sessions_dir=str(tmp_path))
    talk = Talk(client)
    session = talk.until(lambda m: m.type == "hello", "hello").session
    client.pause(True)
    talk.until(lambda m: m.type == "status" and m.phase == "teaching" and m.step is not None,
               "the first teaching step")
    return client, talk, session


def wait_for_exit(client: EngineClient) -> int:
    deadline = time.monotonic() + DEADLINE_S
    while client.alive and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not client.alive, f"the engine still runs after {DEADLINE_S:.0f} s:\n{client.stderr_tail()}"
    return client.returncode


def assert_intact(session: str, capsys) -> None:
    capsys.readouterr()
    assert main(["doctor", session]) == 0, capsys.readouterr()
    assert "healthy" in capsys.readouterr().out
    state = Session.open(session).state()  # what was saved before the stop is there
    assert sorted(state.demos) == [0] and sorted(state.evaluated) == [0] and not state.finished


def test_every_malformed_frame_and_a_flood_of_them_get_error_replies_and_pause_and_quit_work(
        tmp_path, capsys):
    client, talk, session = start(tmp_path)
    try:
        for what, raw, expected in MALFORMED:
            client._sock.sendall(raw)
            reply = talk.refusal()
            assert expected in reply, (what, reply)
            assert len(reply) < 500, (what, reply)  # the reply quotes the problem, not the frame
            assert client.alive
        client.pause(False)  # still listening
        talk.paused(False)
        client.pause(True)
        talk.paused(True)

        count = 20_000
        flood = json_frame('{"type": ["quit"]}') * count
        flood += json_frame('{"type": "pause", "on": false}')
        sender = threading.Thread(target=client._sock.sendall, args=(flood,), daemon=True)
        sender.start()  # in a thread: the engine reads no faster than its replies are read
        for _ in range(count):
            assert "'type' must be a string" in talk.refusal()
        talk.paused(False)  # every frame answered, in order, and the session still obeys
        sender.join(DEADLINE_S)

        client.quit()
        finished = talk.until(lambda m: m.type == "finished", "finished")
        assert not finished.complete and finished.reason == "the app asked to quit"
        assert wait_for_exit(client) == 0
    finally:
        client.close()
    assert_intact(session, capsys)


@pytest.mark.parametrize("raw", [
    json_frame('{"type": ["quit"]}'), json_frame(DEEP_100K), json_frame('{"n": ' + "9" * 5000 + "}"),
], ids=["type-list", "deep", "long-int"])
def test_a_connection_lost_after_a_malformed_frame_stops_the_engine_safely(tmp_path, capsys, raw):
    client, talk, session = start(tmp_path)
    try:
        client._sock.sendall(raw)
        talk.refusal()
        client._sock.shutdown(socket.SHUT_RDWR)  # the app is gone, without a quit
        assert wait_for_exit(client) == 0
        assert "stopped: the app disconnected" in client.stderr_tail()
    finally:
        client.close()
    assert_intact(session, capsys)


def test_bytes_that_are_not_frames_get_an_error_reply_and_stop_the_engine_safely(tmp_path, capsys):
    # A JSON line without a length in front: its first four bytes read as a length of 2 GB, so the
    # stream cannot be followed any further.
    client, talk, session = start(tmp_path)
    try:
        with contextlib.suppress(BrokenPipeError, ConnectionResetError):  # it may hang up first
            client._sock.sendall(b'{"type": "quit"' + b" " * 1_000_000)  # a huge line, no newline
        assert "cannot be read as frames" in talk.refusal()
        finished = talk.until(lambda m: m.type == "finished", "finished")
        assert not finished.complete and "not frames of the protocol" in finished.reason
        assert wait_for_exit(client) == 0
    finally:
        client.close()
    assert_intact(session, capsys)
