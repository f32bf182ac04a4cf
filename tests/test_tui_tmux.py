"""The app in a real terminal (tmux): resized during playback, and keys that arrive in one read.

Each check polls the pane for what it expects within a generous bound; nothing is timed."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from tui_fakes import make_session  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (apt-get install -y tmux)")
ROOT = Path(__file__).parents[1]


class Pane:
    """One tmux session running ``code`` (Python) in a terminal of ``size``."""

    def __init__(self, tmp_path: Path, code: str, size: tuple[int, int], leader: str | None = None) -> None:
        """``leader``: Python code run in the pane's place, the terminal's session leader, with
        ``code`` as its first argument (else a shell runs ``code`` and echoes its exit status)."""
        self.name = f"aia-test-{os.getpid()}-{time.monotonic_ns()}"
        # a server of its own, so no other tmux user can disturb it (a short path: sockets allow 108 bytes)
        self.socket = Path(tempfile.gettempdir()) / f"{self.name}.sock"
        env = f"XDG_CONFIG_HOME={tmp_path} TERM=xterm-256color COLORTERM=truecolor"
        # COLUMNS/LINES from pytest's environment would override the pane's real size
        python = f"env -u COLUMNS -u LINES {env} {sys.executable}"
        if leader is None:
            command = f"cd {ROOT} && {python} -c \"{code}\"; echo EXIT=$?; sleep 30"
        else:
            command = f"cd {ROOT} && exec {python} -c {shlex.quote(leader)} {shlex.quote(code)}"
        self.tmux("new-session", "-d", "-s", self.name, "-x", str(size[0]), "-y", str(size[1]), command)

    def tmux(self, *args: str) -> str:
        done = subprocess.run(["tmux", "-S", str(self.socket), *args], capture_output=True, text=True)
        assert done.returncode == 0, f"tmux {args[0]} failed: {done.stderr}"
        return done.stdout

    def text(self, styles: bool = False) -> str:
        return self.tmux("capture-pane", "-p", *(["-e"] if styles else []), "-t", self.name)

    def wait_for(self, pattern: str, timeout: float = 60.0) -> str:
        return self.wait_until(lambda pane: re.search(pattern, pane), f"{pattern!r} never appeared", timeout)

    def wait_until(self, condition, what: str, timeout: float = 60.0, styles: bool = False) -> str:
        """The pane once ``condition(pane)`` holds; ``styles``: the pane with its colour escapes."""
        deadline = time.monotonic() + timeout
        while True:
            pane = self.text(styles)
            assert "Traceback" not in pane, pane
            if condition(pane):
                return pane
            assert time.monotonic() < deadline, f"{what}:\n{pane}"
            time.sleep(0.2)

    def keys(self, *keys: str) -> None:
        self.tmux("send-keys", "-t", self.name, *keys)

    def raw(self, data: bytes) -> None:
        """``data`` written to the app in one piece, as one terminal read."""
        self.tmux("send-keys", "-t", self.name, "-H", *(f"{b:02x}" for b in data))

    def resize(self, width: int, height: int) -> None:
        self.tmux("resize-window", "-t", self.name, "-x", str(width), "-y", str(height))

    def close(self) -> None:
        subprocess.run(["tmux", "-S", str(self.socket), "kill-server"], capture_output=True)
        self.socket.unlink(missing_ok=True)


def selected(styled: str, label: str, value: str) -> bool | None:
    """Whether the field after ``label`` shows ``value`` selected: on a background other than
    the rest of the field's (None: the field has no background of its own, it is not focused)."""
    line = next((line for line in styled.splitlines() if label in line), "")
    behind_value = re.search(rf"{re.escape(label)}.*?\x1b\[48;([0-9;]*)m{re.escape(value)}", line)
    behind_rest = re.search(rf"{re.escape(label)}.*?{re.escape(value)}.*?\x1b\[48;([0-9;]*)m {{4,}}", line)
    if behind_value is None or behind_rest is None:
        return None
    return behind_value.group(1) != behind_rest.group(1)


@pytest.fixture
def pane_factory(tmp_path):
    panes: list[Pane] = []

    def make(code: str, size: tuple[int, int] = (120, 40), leader: str | None = None) -> Pane:
        panes.append(Pane(tmp_path, code, size, leader))
        return panes[-1]

    yield make
    for pane in panes:
        pane.close()


def test_playback_survives_resizes_in_a_real_terminal(tmp_path, pane_factory):
    root = tmp_path / "sessions"
    session = make_session(root, "tmux-session", rounds=2)
    pane = pane_factory(f"from aia_tui.app import run_review; import sys; "
                        f"sys.exit(run_review({str(session)!r}, sessions_dir={str(root)!r}, graphics='halfblock'))")
    pane.wait_for("Success per round", timeout=120)  # the first start imports the app
    pane.keys("3")
    pane.wait_for(r"r1 e0")
    pane.keys("Down", "Enter")
    pane.wait_for(r"step 1/12")
    for (width, height), expected in (((100, 30), r"step 2/12"), ((80, 24), r"step 3/12"),
                                      ((60, 18), r"The terminal is 60×18; AIA Studio needs at"),
                                      ((120, 40), r"step 4/12")):
        pane.resize(width, height)
        if width >= 80:
            pane.wait_for(rf"(?m)^ AIA Studio · review · tmux-session.*\n(.*\n){{{height - 2}}}.*\^p palette")
            pane.keys("Right")
        text = pane.wait_for(expected)
        lines = text.rstrip("\n").split("\n")  # (tmux leaves out blank lines at the bottom)
        assert len(lines) <= height and all(len(line) <= width for line in lines)
    pane.keys("q")
    pane.wait_for("Quit AIA Studio?")
    pane.keys("y")
    pane.wait_for("EXIT=0")


def test_keys_in_one_read_keep_their_order_in_a_real_terminal(tmp_path, pane_factory):
    root = tmp_path / "sessions"
    pane = pane_factory(f"from aia_tui.app import run_teach; import sys; "
                        f"sys.exit(run_teach(sessions_dir={str(root)!r}, graphics='halfblock'))")
    pane.wait_for("stages: ", timeout=120)  # the task catalog is in: the form is complete
    # Tab moves the focus once the key has bubbled up to the app, and keys sent before that
    # would go to the field before; so wait for the focus to arrive (the field's text is then
    # selected), then for End to end the selection.
    pane.keys("Tab", "Tab", "Tab", "Tab", "Tab")  # task, method, teacher, cameras, colours, then rounds
    pane.wait_until(lambda text: selected(text, "Rounds", "3"), "the rounds field never took the focus", styles=True)
    pane.keys("End")
    pane.wait_until(lambda text: selected(text, "Rounds", "3") is False, "End left the text selected", styles=True)
    # from "3": "395" and "152" exceed the 50 rounds there can be, so they are refused
    for data, shown in ((b"4", "34"), (b"\x7f9", "39"), (b"\x7f\x7f12", "12"), (b"\x1b[D5", "12"), (b"\x7f3", "32")):
        pane.raw(data)
        pane.wait_for(rf"Rounds +{shown} ")
    pane.tmux("set-buffer", "-b", pane.name, "9" * 3000 + "abc")
    pane.tmux("paste-buffer", "-p", "-d", "-b", pane.name, "-t", pane.name)  # a bracketed paste
    pane.raw(b"\x7f")  # and the app is still there to take a key after it: "3" goes, left of the cursor
    pane.wait_for(r"Rounds +2 ")
    pane.keys("C-q")
    pane.wait_for("Quit AIA Studio?")
    pane.keys("y")
    pane.wait_for("EXIT=0")


# The app in the terminal's place, as `tmux new "aia"` or an SSH command runs it: SIGHUP reaches it.
APP_LEADS = "import sys; exec(sys.argv[1])"
# A parent in its place that outlives the hang-up, as make under `make run` does: it catches
# SIGHUP (a handler, so the app starts with SIGHUP's default) and waits; nothing reaches the app.
PARENT_WAITS = ("import signal, subprocess, sys; signal.signal(signal.SIGHUP, lambda *_: None); "
                "subprocess.call([sys.executable, '-c', sys.argv[1]])")


@pytest.mark.parametrize("leader", [APP_LEADS, PARENT_WAITS], ids=["app-leads", "parent-waits"])
def test_the_app_ends_when_its_terminal_hangs_up(tmp_path, pane_factory, leader):
    root = tmp_path / "sessions"
    session = make_session(root, "hangup-session", rounds=1)
    pid_file, status_file = tmp_path / "pid", tmp_path / "status"
    pane = pane_factory(f"import os, sys; open({str(pid_file)!r}, 'w').write(str(os.getpid())); "
                        f"from aia_tui.app import run_review; "
                        f"code = run_review({str(session)!r}, sessions_dir={str(root)!r}, graphics='halfblock'); "
                        f"open({str(status_file)!r}, 'w').write(str(code))", leader=leader)
    pane.wait_for("Success per round", timeout=120)
    pid = int(pid_file.read_text())
    pane.close()  # the terminal goes away, as when an SSH link drops
    try:
        deadline = time.monotonic() + 60
        while not status_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert status_file.exists(), "the app ran on after its terminal hung up"
        assert status_file.read_text() == "129"  # ended by itself, with SIGHUP's status
    finally:
        try:
            os.kill(pid, signal.SIGKILL)  # a failed check leaves no app spinning on a dead terminal
        except ProcessLookupError:
            pass
