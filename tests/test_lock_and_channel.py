"""One writer per session, and an engine channel only its user can reach.

The lock: a second writer is refused with the holder's pid, host and start time; the lock of a
writer that died (SIGKILL, or a torn lock file) is taken over, by exactly one of several
processes racing for it. The channel: the engine listens on a Unix socket (mode 0600) in a 0700
directory; another user cannot connect; there is no TCP option at all.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from aia_engine.cli import main
from aia_engine.data.lock import SessionLock, SessionLockedError
from aia_engine.engine.transport import listen
from aia_engine.server import build_parser

ROOT = Path(__file__).resolve().parents[1]
HOLD = """
import sys, time
from aia_engine.data.lock import SessionLock
with SessionLock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(60)
"""


def holder(session: Path) -> subprocess.Popen:
    """Another process holding the session's lock."""
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(session)], stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "held"
    return process


def test_a_second_writer_is_refused_with_the_holders_pid_and_start_time(tmp_path, capsys):
    process = holder(tmp_path)
    try:
        started = json.loads((tmp_path / "lock").read_text())["started"]
        since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started))
        expected = f"{tmp_path} is being written by process {process.pid} on {socket.gethostname()} (since {since})"
        with pytest.raises(SessionLockedError, match=re.escape(expected)):
            SessionLock(tmp_path).acquire()
        (tmp_path / "session.json").write_text(json.dumps({"schema": 1, "spec": {"task": "push_button",
                                                                                   "method": "bc"}}))
        assert main(["resume", str(tmp_path)]) == 1  # the command line says the same
        assert expected in " ".join(capsys.readouterr().err.split())
    finally:
        process.kill()
        process.wait()


def test_the_lock_of_a_killed_writer_is_taken_over(tmp_path):
    process = holder(tmp_path)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert json.loads((tmp_path / "lock").read_text())["pid"] == process.pid  # left behind ...
    assert not SessionLock(tmp_path).in_use()
    with SessionLock(tmp_path) as lock:  # ... and taken over
        assert lock.held and json.loads((tmp_path / "lock").read_text())["pid"] == os.getpid()
    assert not (tmp_path / "lock").exists()


@pytest.mark.parametrize("content", ["", '{"pid": 12', json.dumps({"pid": 1, "host": socket.gethostname(),
                                                                     "started": 0})])
def test_a_torn_lock_or_one_that_no_process_holds_is_stale(tmp_path, content):
    # pid 1 is alive: a pid alone cannot tell (pids are reused); the kernel's flock can.
    (tmp_path / "lock").write_text(content)
    with SessionLock(tmp_path) as lock:
        assert lock.held


RACE = """
import sys, time
from pathlib import Path
from aia_engine.data.lock import SessionLock, SessionLockedError
go = Path(sys.argv[2])
while not go.exists():
    time.sleep(0.001)
try:
    lock = SessionLock(sys.argv[1]).acquire()
except SessionLockedError:
    print("refused", flush=True)
else:
    print("took it", flush=True)
    time.sleep(2)
"""


def test_of_several_processes_taking_over_one_stale_lock_only_one_gets_it(tmp_path):
    (tmp_path / "lock").write_text(json.dumps({"pid": 999999, "host": socket.gethostname(), "started": 0}))
    go = tmp_path / "go"
    racers = [subprocess.Popen([sys.executable, "-c", RACE, str(tmp_path), str(go)], stdout=subprocess.PIPE,
                               text=True) for _ in range(4)]
    time.sleep(1.0)  # all of them waiting for the start
    go.touch()
    outcomes = sorted(p.communicate(timeout=30)[0].strip() for p in racers)
    assert outcomes == ["refused", "refused", "refused", "took it"]


# -- the channel between app and engine --------------------------------------------------------


def test_the_engine_socket_is_private_to_its_user(tmp_path):
    private = Path(tempfile.mkdtemp(prefix="aia-engine-test-"))  # as the app makes it: mode 0700 in /tmp
    try:
        server = listen(private / "engine.sock")
        try:
            assert oct(private.stat().st_mode & 0o777) == "0o700"
            assert oct((private / "engine.sock").stat().st_mode & 0o777) == "0o600"
            if os.getuid() == 0:
                assert connect_as_nobody(private / "engine.sock") == "PermissionError"
        finally:
            server.close()
    finally:
        shutil.rmtree(private)


def test_a_shared_socket_would_be_reachable_so_the_check_above_means_something(tmp_path):
    if os.getuid() != 0:
        pytest.skip("connecting as another user needs root to switch users")
    shared = Path(tempfile.mkdtemp(prefix="aia-engine-test-"))
    try:
        shared.chmod(0o755)
        server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        server.bind(str(shared / "engine.sock"))
        os.chmod(shared / "engine.sock", 0o666)
        server.listen(1)
        try:
            assert connect_as_nobody(shared / "engine.sock") == "connected"
        finally:
            server.close()
    finally:
        shutil.rmtree(shared)


def connect_as_nobody(path: Path) -> str:
    """Try to connect to ``path`` from a child process running as the user nobody."""
    code = ("import os, socket, sys\n"
            "os.setgid(65534); os.setuid(65534)\n"
            "s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)\n"
            "try:\n    s.connect(sys.argv[1]); print('connected')\n"
            "except OSError as exc:\n    print(type(exc).__name__)\n")
    return subprocess.run([sys.executable, "-I", "-c", code, str(path)], capture_output=True, text=True,
                          check=True).stdout.strip()


def test_there_is_no_tcp_option_and_no_network_socket():
    flags = {flag for action in build_parser()._actions for flag in action.option_strings}
    assert not flags & {"--host", "--port", "--tcp", "--listen", "--bind"}
    sources = [*(ROOT / "aia_engine").rglob("*.py"), *(ROOT / "aia_tui").rglob("*.py")]
    network = [str(p.relative_to(ROOT)) for p in sources
               if re.search(r"AF_INET|create_server|\.bind\(\(", p.read_text())]
    assert network == []
