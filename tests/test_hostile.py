"""Untrusted text: session names, notes, task labels and file names carrying terminal escape
sequences or Rich / Textual markup are shown literally, never interpreted: in the command
line's output, in exports, and in the terminal app."""

from __future__ import annotations

import asyncio
import csv
import json
import re
import sys
from pathlib import Path

import pytest

from aia_engine.cli import main
from aia_engine.data.export import FORMATS
from aia_tui.app import AiaApp
from aia_tui.components.review import ReviewScreen
from aia_tui.components.teach import TeachScreen

sys.path.insert(0, str(Path(__file__).parent))
from test_tui import screen_text, until  # noqa: E402
from tui_fakes import FakeClient, fake_catalog, make_session  # noqa: E402

TITLE = "\x1b]0;pwned\x07"  # sets the terminal's title; an unended one swallows what follows
CLEAR = "\x1b[2J"  # clears the screen
RICH = "[bold red]x[/]"
CLICK = "[@click=app.quit]q[/]"  # Textual markup: clicking it would run the action
LINK = "[link=https://example.com]l[/link]"
OPEN = "[reverse]y"  # an unclosed tag: read as markup, it would style all that follows
NAME = f"{CLEAR}{OPEN}"  # a directory name: no slash
TASK = f"{RICH}{TITLE}"
TEACHER = f"{CLICK}\x1b[31m"
NOTE = f"<script>{LINK}</script>{CLEAR}"
RAW = ("\x1b", "\x07", "\x9b")  # ESC, BEL, CSI: none may reach a terminal


def assert_no_raw_controls(text: str) -> None:
    for char in RAW:
        assert char not in text, f"{char!r} reached the output: {text!r}"


def hostile_session(root: Path, name: str = NAME, finished: bool = True) -> Path:
    return make_session(root, name, finished=finished, spec={"task": TASK, "teacher": TEACHER, "name": NOTE})


def out_of(capsys) -> str:
    captured = capsys.readouterr()
    return captured.out + captured.err


# -- the command line ---------------------------------------------------------------------------


def test_aia_sessions_shows_names_and_labels_literally(tmp_path, capsys):
    hostile_session(tmp_path / "sessions")
    assert main(["sessions", "--sessions-dir", str(tmp_path / "sessions")]) == 0
    out = out_of(capsys)
    assert_no_raw_controls(out)
    assert "\\x1b[2J[reverse]y" in out  # the name, escapes visible, markup as written
    assert "[bold red]x[/]\\x1b]0;pwned\\x07" in out  # the task label
    assert "[@click=app.quit]q[/]\\x1b[31m" in out  # the teacher
    broken = make_session(tmp_path / "broken", f"{TITLE}b")
    (broken / "session.json").write_text("{")
    assert main(["sessions", "--sessions-dir", str(tmp_path / "broken")]) == 0
    out = out_of(capsys)
    assert_no_raw_controls(out)
    assert "\\x1b]0;pwned\\x07b" in out and "unreadable" in out


def test_errors_and_progress_show_hostile_paths_literally(tmp_path, capsys):
    assert main(["resume", str(tmp_path / NAME)]) == 1
    out = out_of(capsys)
    assert_no_raw_controls(out)
    assert f"{tmp_path}/\\x1b[2J[reverse]y is not a directory" in " ".join(out.split())


def test_aia_doctor_shows_hostile_file_names_literally(tmp_path, capsys):
    session = hostile_session(tmp_path)
    (session / "episodes" / f"r09_e00000{TITLE}{OPEN}.npz").write_bytes(b"")
    assert main(["doctor", str(session)]) == 1
    out = " ".join(out_of(capsys).split())
    assert_no_raw_controls(out)
    assert "episodes/r09_e00000\\x1b]0;pwned\\x07[reverse]y.npz: on disk but not in the journal" in out


@pytest.mark.parametrize("fmt", FORMATS)
def test_aia_export_escapes_hostile_text_in_every_format(tmp_path, capsys, fmt):
    session = hostile_session(tmp_path)
    description = json.loads((session / "session.json").read_text())
    description["teacher"] = {"name": "typical", "description": f"<img src=x onerror=alert(1)>{TITLE}"}
    (session / "session.json").write_text(json.dumps(description))
    out_file = tmp_path / f"summary.{fmt}"
    assert main(["export", str(session), "--format", fmt, "--out", str(out_file)]) == 0
    assert_no_raw_controls(out_of(capsys))
    text = out_file.read_text()
    assert_no_raw_controls(text)
    if fmt == "html":
        assert "<script" not in text and "<img" not in text
        assert "&lt;script&gt;[link=https://example.com]l[/link]&lt;/script&gt;\\x1b[2J" in text
        assert "&lt;img src=x onerror=alert(1)&gt;\\x1b]0;pwned\\x07" in text
    elif fmt == "md":
        assert not re.search(r"(?<!\\)<", text) and r"\<script\>" in text  # every < escaped
    elif fmt == "json":
        assert json.loads(text)["session"]["name"] == NOTE  # the data itself, intact
    else:
        assert any("\\x1b" in cell for row in csv.reader(text.splitlines()) for cell in row) or TASK not in text


# -- the terminal app ---------------------------------------------------------------------------


CATALOG = fake_catalog(tasks={"pick_and_lift": (TASK, [TASK, CLICK])}, methods={"aia": RICH},
                       profiles={"typical": TEACHER})


def notifications(app) -> list[str]:
    """The messages of the app's notifications (toasts), as they are shown."""
    return [f"{n.title or ''} {n.message}" for n in app._notifications]


def app_for(root: Path, tmp_path: Path, session: Path, **kwargs) -> AiaApp:
    FakeClient.instances.clear()
    return AiaApp(sessions_dir=root, settings_path=tmp_path / "tui.json", catalog_loader=lambda: CATALOG,
                  client_factory=FakeClient.factory(session), **kwargs)


def shown_literally(text: str) -> None:
    """No control character reached the screen, and no markup was read as markup."""
    assert_no_raw_controls(text)
    for markup in (RICH, CLICK, "[31m"):
        assert markup in text, f"{markup!r} is not shown as written"


def test_the_review_screen_shows_hostile_names_literally(tmp_path):
    root = tmp_path / "sessions"
    session = hostile_session(root)
    damaged = make_session(root, f"[@click=app.quit]q{TITLE}damaged")
    (damaged / "journal.jsonl").write_bytes(b"not json\n")

    async def review():
        app = app_for(root, tmp_path, session, review=True)
        async with app.run_test(size=(120, 40)) as pilot:
            await until(pilot, lambda: isinstance(app.screen, ReviewScreen) and app.screen.sessions)
            table = app.screen.query_one("#review-sessions")
            names = [s.name for s in app.screen.sessions]
            table.move_cursor(row=names.index(damaged.name))
            await pilot.press("enter")  # a damaged session says so in a notification
            await until(pilot, lambda: "damaged: journal.jsonl" in "\n".join(notifications(app)))
            listed = screen_text(app) + "\n".join(notifications(app))
            table.move_cursor(row=names.index(session.name))
            await pilot.press("enter")
            await until(pilot, lambda: app.screen.detail is not None)
            return listed, screen_text(app), app.return_code

    listed, opened, code = asyncio.run(review())
    assert code is None  # the click markup did not quit the app
    for text in (listed, opened):
        assert_no_raw_controls(text)
    # controls shown escaped, as the CLI shows them (aia_engine.text.visible)
    assert f"[@click=app.quit]q\\x1b]0;pwned\\x07damaged: journal.jsonl" in listed
    assert f"review · \\x1b[2J{OPEN} · {RICH}\\x1b]0;pwned" in opened
    assert f"teacher {CLICK}\\x1b[31m" in opened


def test_the_teach_screen_shows_hostile_engine_text_literally(tmp_path):
    root = tmp_path / "sessions"
    session = hostile_session(root, finished=False)

    async def teach():
        app = app_for(root, tmp_path, session, start={"task": "pick_and_lift", "method": "aia"})
        async with app.run_test(size=(120, 40)) as pilot:
            await until(pilot, lambda: FakeClient.instances and isinstance(app.screen, TeachScreen)
                        and app.screen.client is not None)
            client = FakeClient.instances[-1]
            client.hello(session=str(session), task=TASK, method=RICH, teacher=TEACHER,
                         stage_names=[TASK, CLICK], rounds=1, episodes_per_round=1, interactive=False)
            client.emit(type="log", level="warning", text=f"{CLICK} said {TITLE}")
            await until(pilot, lambda: f"{CLICK} said" in screen_text(app) + "\n".join(notifications(app)))
            live = screen_text(app) + "\n".join(notifications(app))
            client.emit(type="error", message=f"{TEACHER} failed")
            client.die(1, last_words=f"{CLEAR}{OPEN}")
            await until(pilot, lambda: "failed" in (shown := screen_text(app) + "\n".join(notifications(app)))
                        and f"\\x1b[2J{OPEN}" in shown)
            return live, screen_text(app) + "\n".join(notifications(app)), app.return_code

    live, died, code = asyncio.run(teach())
    assert code is None
    shown_literally(live + died)
    assert f"{RICH}\\x1b]0;pwned" in live and f"{CLICK} said" in live
    assert f"\\x1b[2J{OPEN}" in died and "failed" in died
