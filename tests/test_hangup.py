"""A hung-up terminal, as the app finds it: ioctls that fail, writes that fail with EIO."""

from __future__ import annotations

import errno
import io
import os

import pytest

from aia_tui.hangup import QuietStream, detach_terminal, hung_up


def test_a_pty_whose_other_end_closed_is_hung_up():
    controller, terminal = os.openpty()
    try:
        assert not hung_up(terminal)
        os.close(controller)
        assert hung_up(terminal)
    finally:
        os.close(terminal)


class Failing(io.StringIO):
    def __init__(self, code: int) -> None:
        super().__init__()
        self.code, self.writes = code, 0

    def write(self, text: str) -> int:
        self.writes += 1
        raise OSError(self.code, os.strerror(self.code))


def test_writes_that_fail_with_eio_mark_the_terminal_gone_and_stop():
    target = Failing(errno.EIO)
    stream = QuietStream(target)
    assert stream.write("abc") == 3 and stream.failed
    stream.write("more")
    stream.flush()
    assert target.writes == 1  # nothing more goes to a terminal that is gone


def test_other_write_errors_pass_as_before():
    stream = QuietStream(Failing(errno.EAGAIN))
    with pytest.raises(BlockingIOError):
        stream.write("abc")
    assert not stream.failed


def test_a_stream_that_works_is_passed_through():
    target = io.StringIO()
    stream = QuietStream(target)
    assert stream.write("abc") == 3
    stream.flush()
    assert target.getvalue() == "abc" and stream.getvalue() == "abc" and not stream.failed


def test_detaching_puts_dev_null_in_the_terminals_place():
    controller, terminal = os.openpty()
    os.close(controller)
    try:
        with pytest.raises(OSError) as failed:
            os.write(terminal, b"x")
        assert failed.value.errno == errno.EIO
        detach_terminal([terminal])
        assert os.write(terminal, b"x") == 1 and os.read(terminal, 10) == b""
    finally:
        os.close(terminal)
