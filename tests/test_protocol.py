"""The engine/app protocol: framing, latest-wins frames, ordered commands, bad input."""

import socket
import struct

import pytest

from aia_engine.protocol import (
    Frame,
    MessageReader,
    MessageWriter,
    ProtocolError,
    decode_payload,
    encode_frame,
    encode_message,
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
    with pytest.raises(ProtocolError):
        MessageReader(b).read()
