"""Bad input met with a clear message and the right exit status, never a traceback.

A session.json is checked against SessionSpec, the one schema of a session's settings, on every
read (doctor, resume, sessions, export); the parsers of `aia run`, `aia teach` and the engine
process take their options from the same schema. Every path argument is checked before a
command starts. The hostile-file commands run in a subprocess under a memory limit, so a
regression fails the test instead of exhausting the machine.
"""

import json
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from aia_engine import limits
from aia_engine.cli import main
from aia_tui.cli import build_parser  # the whole `aia` parser, the app's commands too
from aia_engine.data.session import SessionSpec, spec_fields, spec_problems
from aia_engine.server import build_parser as engine_parser
from aia_engine.teach.sessions import create_session

MEMORY_LIMIT = 3 * 2**30  # bytes of address space for a command reading a hostile file
LONG_NAME = "n" * 5000


def aia(*args: str) -> subprocess.CompletedProcess:
    def limit_memory() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))

    return subprocess.run([sys.executable, "-m", "aia_engine.cli", *args], capture_output=True, text=True,
                          timeout=300, preexec_fn=limit_memory)


@pytest.fixture(scope="module")
def valid_session(tmp_path_factory) -> Path:
    """A session as `aia run` creates it, before any work: session.json and its journal."""
    spec = SessionSpec(task="push_button", method="aia", rounds=1, episodes_per_round=1, initial_demos=1,
                       eval_episodes=1, eval_workers=1, pretrain_updates=1, finetune_epochs=1)
    return create_session(spec, str(tmp_path_factory.mktemp("valid") / "s")).path


def with_spec(valid: Path, target: Path, **changes) -> Path:
    """A copy of ``valid`` whose session.json spec has ``changes`` (None removes a field)."""
    shutil.copytree(valid, target)
    description = json.loads((target / "session.json").read_text())
    for key, value in changes.items():
        if value is None:
            description["spec"].pop(key)
        else:
            description["spec"][key] = value
    (target / "session.json").write_text(json.dumps(description))
    return target


def whole(field: str) -> str:
    low, high = next(f for f in spec_fields() if f.name == field).metadata["range"]
    return f"is not a whole number from {low} to {high}"


NAMED = ("task", "method", "teacher")

# Each bad value the issue found; then what doctor and resume must name.
BAD_SPECS = [
    ("rounds", "3", "'3' " + whole("rounds")),
    ("episodes_per_round", 2.5, "2.5 " + whole("episodes_per_round")),
    ("seed", "x", "'x' " + whole("seed")),
    ("seed", -7, "-7 " + whole("seed")),
    ("seed", 1e23, "1e+23 " + whole("seed")),
    ("eval_episodes", 0, "0 " + whole("eval_episodes")),
    ("finetune_epochs", -3, "-3 " + whole("finetune_epochs")),
    ("task", 5, "5 is not a text string"),
    ("rounds", 10**21, f"{10**21} " + whole("rounds")),
    ("rounds", 1e21, "1e+21 " + whole("rounds")),
    ("initial_demos", 10**14, f"{10**14} " + whole("initial_demos")),
    ("eval_workers", 10**5, f"{10**5} " + whole("eval_workers")),
    ("rounds", -5, "-5 " + whole("rounds")),
    ("initial_demos", -1, "-1 " + whole("initial_demos")),
    ("eval_workers", 0, "0 " + whole("eval_workers")),
    ("episodes_per_round", -2, "-2 " + whole("episodes_per_round")),
    ("rounds", True, "True " + whole("rounds")),
    ("task", "juggle", "unknown task 'juggle'; valid tasks: pick_and_lift"),
    ("method", "magic", "unknown method 'magic'; valid methods: bc"),
    ("teacher", "genius", "unknown teacher 'genius'; valid teachers: expert"),
    ("name", "x" * (limits.MAX_NAME_LENGTH + 1),
     f"'{'x' * 39}… ({limits.MAX_NAME_LENGTH + 1} characters) is longer than {limits.MAX_NAME_LENGTH} characters"),
]


@pytest.mark.parametrize("field, value, problem", BAD_SPECS, ids=lambda v: str(v)[:12])
def test_doctor_and_resume_name_an_invalid_spec_field(valid_session, tmp_path, capsys, field, value, problem):
    session = with_spec(valid_session, tmp_path / "s", **{field: value})
    journal = (session / "journal.jsonl").read_bytes()

    assert main(["doctor", str(session)]) == 1
    out = capsys.readouterr().out
    assert f"session.json: invalid spec: {field}: {problem}" in out and "healthy" not in out

    assert main(["resume", str(session)]) == 1
    err = capsys.readouterr().err
    assert f"has an invalid spec: {field}: {problem}" in err
    assert (session / "journal.jsonl").read_bytes() == journal  # nothing was done

    if field not in NAMED:  # a listing or an export shows a name (escaped) without loading the registries
        assert main(["export", str(session)]) == 1
        assert f"{field}: {problem}" in capsys.readouterr().err


def test_a_valid_spec_is_healthy(valid_session, tmp_path, capsys):
    assert main(["doctor", str(valid_session)]) == 0
    assert "healthy" in capsys.readouterr().out
    # rounds 0 is a session of pre-training and its evaluation only (a sweep's BC cells and bases)
    assert main(["doctor", str(with_spec(valid_session, tmp_path / "s", rounds=0))]) == 0


@pytest.mark.parametrize("changes, problem", [
    ({"task": None}, "task is missing"),
    ({"colour": "red"}, "unknown field 'colour'"),
])
def test_missing_and_unknown_fields_are_named(valid_session, tmp_path, capsys, changes, problem):
    session = with_spec(valid_session, tmp_path / "s", **changes)
    assert main(["doctor", str(session)]) == 1
    assert problem in capsys.readouterr().out


@pytest.mark.parametrize("spec_text, problem", [
    ('"spec": 7', "the spec must be an object of settings, not 7"),
    ('"spec": {"task": "push_button", "method": "bc", "seed": ' + "9" * 5000 + "}", "not valid JSON"),
    ('"spec": ' + "[" * 100_000 + "]" * 100_000, "not valid JSON"),
])
def test_hostile_session_json_is_refused_in_a_subprocess_without_a_traceback(valid_session, tmp_path, spec_text,
                                                                             problem):
    session = tmp_path / "s"
    shutil.copytree(valid_session, session)
    (session / "session.json").write_text('{"schema": 1, ' + spec_text + "}")
    for command in ("doctor", "resume"):
        out = aia(command, str(session))
        assert out.returncode == 1, out.stderr
        assert problem in out.stdout + out.stderr
        assert "Traceback" not in out.stderr


def test_sessions_lists_an_invalid_spec_as_unreadable_naming_the_field(valid_session, tmp_path, capsys):
    with_spec(valid_session, tmp_path / "root" / "bad", rounds=-1)
    assert main(["sessions", "--sessions-dir", str(tmp_path / "root")]) == 0
    assert "rounds: -1 is not a whole number from 0 to 50" in " ".join(capsys.readouterr().out.split())


def test_usage_errors_still_exit_2(capsys):
    for argv in (["run", "--task", "juggle", "--method", "bc"], ["doctor"], ["sessions", "--bogus"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2


# -- the command lines take the schema's ranges ------------------------------------------------


RANGED = [f for f in spec_fields() if "range" in f.metadata]
PARSERS = {
    "aia run": lambda argv: build_parser().parse_args(["run", "--task", "push_button", "--method", "bc", *argv]),
    "aia teach": lambda argv: build_parser().parse_args(["teach", *argv]),
    "engine": lambda argv: engine_parser().parse_args(["--socket", "x", *argv]),
}


def option_of(field) -> str:
    return "--" + (field.metadata["option"] or field.name).replace("_", "-")


@pytest.mark.parametrize("parser", PARSERS)
@pytest.mark.parametrize("field", RANGED, ids=lambda f: f.name)
def test_every_parser_takes_exactly_the_schema_range(parser, field, capsys):
    low, high = field.metadata["range"]
    dest = option_of(field)[2:].replace("-", "_")
    for good in (low, high):
        assert getattr(PARSERS[parser]([option_of(field), str(good)]), dest) == good
    for bad in (str(low - 1), str(high + 1), "2.5", "1e21", "9" * 5000):
        with pytest.raises(SystemExit) as info:
            PARSERS[parser]([option_of(field), bad])
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert whole(field.name) in err and "Traceback" not in err
        # the file check says the same of the same number
        if bad.lstrip("-").isdigit() and len(bad) < 100:
            file_problem = spec_problems({"task": "push_button", "method": "bc", field.name: int(bad)})
            assert file_problem == [f"{field.name}: {bad} {whole(field.name)}"]


@pytest.mark.parametrize("parser", PARSERS)
@pytest.mark.parametrize("option, value, problem", [
    ("--task", "juggle", "unknown task 'juggle'"),
    ("--method", "magic", "unknown method 'magic'"),
    ("--teacher", "genius", "unknown teacher"),
])
def test_every_parser_checks_names_against_the_registries(parser, option, value, problem, capsys):
    with pytest.raises(SystemExit) as info:
        PARSERS[parser]([option, value])
    assert info.value.code == 2 and problem in capsys.readouterr().err


def test_the_keyboard_teacher_is_for_the_app_and_the_engine_not_a_headless_run(capsys):
    assert PARSERS["engine"](["--teacher", "keyboard"]).teacher == "keyboard"
    assert PARSERS["aia teach"](["--teacher", "keyboard"]).teacher == "keyboard"
    with pytest.raises(SystemExit):
        PARSERS["aia run"](["--teacher", "keyboard"])
    assert "unknown teacher profile 'keyboard'" in capsys.readouterr().err


def test_parser_defaults_are_the_schema_defaults():
    run = PARSERS["aia run"]([])
    engine = PARSERS["engine"]([])
    for f in RANGED:
        dest = option_of(f)[2:].replace("-", "_")
        assert getattr(run, dest) == getattr(engine, dest) == f.default
    assert PARSERS["aia teach"]([]).rounds is None  # the app's start screen fills them in


# -- paths ---------------------------------------------------------------------------------------


@pytest.fixture
def places(tmp_path) -> dict:
    (tmp_path / "file").write_text("keep me")
    (tmp_path / "dir").mkdir()
    return {"FILE": str(tmp_path / "file"), "DIR": str(tmp_path / "dir"), "LONG": str(tmp_path / LONG_NAME)}


PATH_CASES = [
    (["doctor", "LONG"], "a file name can have at most 255"),
    (["resume", "LONG"], "a file name can have at most 255"),
    (["export", "LONG"], "a file name can have at most 255"),
    (["export", "DIR", "--out", "LONG"], "a file name can have at most 255"),
    (["sessions", "--sessions-dir", "LONG"], "a file name can have at most 255"),
    (["run", "--task", "push_button", "--method", "bc", "--session", "LONG"], "a file name can have at most 255"),
    (["run", "--task", "push_button", "--method", "bc", "--sessions-dir", "LONG"],
     "a file name can have at most 255"),
    (["demos", "--task", "push_button", "--n", "1", "--out", "LONG"], "a file name can have at most 255"),
    (["train", "LONG", "--out", "DIR/x"], "a file name can have at most 255"),
    (["train", "DIR", "--out", "LONG"], "a file name can have at most 255"),
    (["eval", "LONG"], "a file name can have at most 255"),
    (["eval", "--oracle", "--task", "push_button", "--json", "LONG"], "a file name can have at most 255"),
    (["frames", "--out", "LONG"], "a file name can have at most 255"),
    (["run", "--task", "push_button", "--method", "bc", "--session", "FILE"], "FILE is a file, not a directory"),
    (["run", "--task", "push_button", "--method", "bc", "--sessions-dir", "FILE"],
     "FILE is a file, not a directory"),
    (["demos", "--task", "push_button", "--n", "1", "--out", "FILE/sub"],
     "FILE is a file, not a directory, so FILE/sub cannot be used"),
    (["frames", "--out", "FILE"], "FILE is a file, not a directory"),
    (["train", "DIR", "--out", "DIR"], "DIR is a directory; name a file to write"),
    (["train", "DIR", "--out", "/nonexistent/x"], "the directory /nonexistent does not exist"),
    (["eval", "--oracle", "--task", "push_button", "--json", "/nonexistent/x.json"],
     "the directory /nonexistent does not exist"),
    (["eval", "DIR"], "DIR is a directory, not a file"),
    (["train", "FILE", "--out", "DIR/x"], "FILE is not a directory: it is a file"),
    (["train", "DIR", "--init", "/nonexistent/c.safetensors", "--out", "DIR/x"],
     "/nonexistent/c.safetensors is not a file: it does not exist"),
    (["sessions", "--sessions-dir", "/nonexistent"], "/nonexistent is not a directory: it does not exist"),
    (["doctor", "FILE"], "FILE is not a directory: it is a file"),
    (["resume", "/nonexistent"], "/nonexistent is not a directory: it does not exist"),
]


def fill(argv: list[str], places: dict) -> list[str]:
    out = []
    for arg in argv:
        for key, path in places.items():
            if arg == key or arg.startswith(key + "/"):
                arg = path + arg[len(key):]
        out.append(arg)
    return out


@pytest.mark.parametrize("argv, problem", PATH_CASES, ids=lambda v: " ".join(v)[:40] if isinstance(v, list) else "")
def test_a_clumsy_path_is_refused_before_the_command_starts(places, capsys, argv, problem):
    assert main(fill(argv, places)) == 1  # a problem with files, not with the usage
    err = capsys.readouterr().err
    expected = problem.replace("FILE", places["FILE"]).replace("DIR", places["DIR"])
    assert expected in " ".join(err.split()) and "Traceback" not in err
    assert len(err) < 2000  # a 5,000-character name is shown cut short
    assert Path(places["FILE"]).read_text() == "keep me"
    assert list(Path(places["DIR"]).iterdir()) == []


def test_a_clumsy_path_in_a_subprocess_gives_no_traceback(places):
    for argv in (["doctor", places["LONG"]], ["train", places["DIR"], "--out", places["DIR"]],
                 ["frames", "--out", places["FILE"]]):
        out = aia(*argv)
        assert out.returncode == 1 and "error: argument" in out.stderr and "Traceback" not in out.stderr


def test_an_os_error_after_the_checks_names_the_path_and_exits_1(capsys):
    """The last resort: the checks passed, yet the system refused (here /proc takes no directories)."""
    target = "/proc/aia-no-such-place"
    assert main(["demos", "--task", "push_button", "--n", "1", "--out", target]) == 1
    err = capsys.readouterr().err
    assert f"cannot use {target}" in err and "Traceback" not in err


def test_session_wins_over_sessions_dir_and_says_so(tmp_path, capsys):
    root, session = tmp_path / "root", tmp_path / "elsewhere" / "s"
    assert main(["run", "--task", "push_button", "--method", "bc", "--demos", "1", "--pretrain-updates", "1",
                 "--eval-episodes", "1", "--workers", "1", "--session", str(session),
                 "--sessions-dir", str(root)]) == 0
    err = capsys.readouterr().err
    assert "--session wins over --sessions-dir, which is then not used" in err
    assert (session / "session.json").exists() and not root.exists()
    run_help = subprocess.run([sys.executable, "-m", "aia_engine.cli", "run", "--help"], capture_output=True,
                              text=True).stdout
    assert "--session wins over --sessions-dir" in " ".join(run_help.split())
