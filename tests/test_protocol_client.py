"""The app's side of the protocol: what the client does with messages the protocol does not allow
(from a stand-in engine that sends them), and the catalog the engine serves."""

from __future__ import annotations

import dataclasses
import sys
import textwrap

import pytest

from aia_engine.protocol import PROTOCOL_VERSION, Catalog, Error, Finished, Log, Status
from aia_tui.catalog import CatalogError, load_catalog, parse_catalog
from aia_tui.client import EngineClient

# An engine that says what the test gives it (one JSON text per line of its MESSAGES), then waits
# for the app's quit (any frame) or hang-up and ends, as the real engine does.
STAND_IN = textwrap.dedent('''
    import os, socket, struct, sys
    path = sys.argv[sys.argv.index("--socket") + 1]
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path)
    server.listen(1)
    conn, _ = server.accept()
    for line in open(os.environ["MESSAGES"], "rb").read().splitlines():
        payload = b"J" + line
        conn.sendall(struct.pack(">I", len(payload)) + payload)
    conn.settimeout(30)
    conn.recv(1)
''')


def stand_in(tmp_path, monkeypatch, *lines: str) -> EngineClient:
    script = tmp_path / "engine.py"
    script.write_text(STAND_IN)
    (tmp_path / "messages").write_text("\n".join(lines) + "\n")
    monkeypatch.setenv("MESSAGES", str(tmp_path / "messages"))
    return EngineClient([], engine=[sys.executable, str(script)])


def messages(client: EngineClient, n: int) -> list:
    out = []
    while len(out) < n:
        message = client.next_message(30)
        assert message is not None, client.stderr_tail()
        out.append(message)
    return out


def test_the_client_refuses_what_the_protocol_does_not_allow_and_reads_on(tmp_path, monkeypatch):
    with stand_in(tmp_path, monkeypatch,
                  '{"type": "launch", "now": true}',
                  '{"type": "status", "phase": "teaching", "round": "one"}',
                  '{"type": "status", "phase": "teaching", "round": 1, "colour": "red"}',
                  '[1, 2]',
                  'not json',
                  '{"type": "status", "phase": "teaching", "round": 1, "step": 3}',
                  '{"type": "finished", "session": "/s", "complete": true, "reason": "finished"}') as client:
        got = messages(client, 7)
        assert client.alive
    refused = got[:5]
    assert all(isinstance(m, Log) and m.level == "error" for m in refused)
    assert [m.text for m in refused] == [
        "refused a message from the engine: unknown message 'launch'; the messages are catalog, episode_done, "
        "error, eval_progress, finished, hello, log, round_done, status, step, train_progress",
        "refused a message from the engine: status's 'round' must be a whole number, not 'one'",
        "refused a message from the engine: status has no field 'colour'; its fields are " + ", ".join(
            f.name for f in dataclasses.fields(Status)),
        "refused a message from the engine: a JSON message must be an object with a 'type'",
        "refused a message from the engine: not JSON: Expecting value: line 1 column 1 (char 0)",
    ]
    assert got[5] == Status(phase="teaching", round=1, step=3)
    assert got[6] == Finished(session="/s", complete=True, reason="finished")


def test_a_hello_of_another_protocol_version_is_an_error(tmp_path, monkeypatch):
    hello = ('{"type": "hello", "protocol": 99, "session": "/s", "task": "t", "stage_names": [], "max_steps": 1, '
             '"method": "aia", "teacher": "keyboard", "rounds": 1, "episodes_per_round": 1, "interactive": true, '
             '"paced": true, "control_hz": 20, "speed": 1, "deadman_s": 0.25, "move_step_m": 0.009, '
             '"yaw_step_rad": 0.036, "scene_camera": true}')
    with stand_in(tmp_path, monkeypatch, hello) as client:
        (error,) = messages(client, 1)
    assert isinstance(error, Error)
    assert error.message.startswith(f"the engine speaks protocol 99, this app {PROTOCOL_VERSION}")


def test_the_engine_serves_the_catalog_with_the_session_settings():
    catalog = load_catalog()
    assert isinstance(catalog, Catalog) and catalog.protocol == PROTOCOL_VERSION
    assert "push_button" in catalog.tasks and catalog.tasks["push_button"].stages[0] == "correct trajectory"
    assert "aia" in catalog.methods and "typical" in catalog.profiles
    demos = catalog.setting("initial_demos")
    assert demos.option == "--demos" and demos.low == 1 and demos.default == 20
    assert catalog.setting("seed").low == 0
    assert {s.name for s in catalog.settings} == {
        "rounds", "episodes_per_round", "initial_demos", "seed", "eval_episodes", "eval_workers",
        "pretrain_updates", "finetune_epochs"}


@pytest.mark.parametrize("line, problem", [
    ('{"type": "catalog", "tasks": {}, "methods": {}}', "catalog needs 'profiles'"),
    ('{"type": "log", "level": "info", "text": "hi"}', "the engine answered 'log', not a catalog"),
    ('{"type": "catalog", "tasks": {}, "methods": {}, "profiles": {}, "protocol": 1}', "the engine speaks protocol 1"),
    ("[[[[", "malformed"),
])
def test_a_catalog_the_app_cannot_use_is_refused_with_the_reason(line, problem):
    with pytest.raises(CatalogError, match=problem):
        parse_catalog(line)
