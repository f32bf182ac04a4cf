"""The border between engine and app: the engine package never imports the app, and the light
paths (the app itself, every `aia ... --help`, `aia sessions`, the session readers) load neither
torch nor pybullet, each checked in a fresh interpreter. The command line names each command's
implementation, imported only when it runs; an import inside a function says why it is there."""

from __future__ import annotations

import argparse
import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "pybullet")

# Runs the code given on stdin, then prints the heavy modules it loaded.
PROBE = f"""
import sys
code = sys.stdin.read()
try:
    exec(compile(code, "<probe>", "exec"))
except SystemExit:
    pass
import json
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in {HEAVY!r})))
"""


def heavy_modules_after(code: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", PROBE], input=code, capture_output=True, text=True,
                          timeout=300, cwd=ROOT, stdin=None)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def command_parsers(parser: argparse.ArgumentParser,
                    prefix: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every command and subcommand of ``parser`` (``("bench", "sweep")``, ...), with its parser."""
    found = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found.append(((*prefix, name), sub))
                found += command_parsers(sub, (*prefix, name))
    return found


def command_paths(parser: argparse.ArgumentParser) -> list[tuple[str, ...]]:
    return [path for path, _ in command_parsers(parser)]


def test_the_engine_package_never_imports_the_app():
    importers = []
    for path in sorted((ROOT / "aia_engine").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            if any(n == "aia_tui" or n.startswith("aia_tui.") for n in names):
                importers.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert importers == []


def test_light_paths_load_neither_torch_nor_pybullet():
    from aia_tui.cli import build_parser

    commands = command_paths(build_parser())
    assert ("teach",) in commands and ("bench", "latency") in commands and ("run",) in commands
    helps = "\n".join(f"main({[*c, '--help']!r})" for c in [(), *commands])
    probes = {
        "import the app": "import aia_tui.app, aia_tui.client, aia_tui.catalog, aia_tui.cli",
        "aia --help and every command's --help": (
            "import contextlib, io\nfrom aia_tui.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n"
            + "\n".join(f"    try:\n        {line}\n    except SystemExit:\n        pass" for line in helps.splitlines())),
        "the engine process's --help": "from aia_engine.server import main\nmain(['--help'])",
        "the session readers": ("import aia_tui.sessions, aia_engine.data.session, aia_engine.data.episode, "
                                "aia_engine.data.journal, aia_engine.protocol"),
    }
    loaded = {what: heavy_modules_after(code) for what, code in probes.items()}
    assert loaded == {what: [] for what in probes}


@pytest.mark.parametrize("module", ["aia_tui.app", "aia_tui.cli"])
def test_the_app_imports_from_the_engine_only_the_protocol_cli_and_data_readers(module):
    """What of aia_engine the app's modules load (besides the command line's own modules)."""
    code = (f"import sys, json, {module}\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('aia_engine.'))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    engine = json.loads(done.stdout.strip().splitlines()[-1])
    allowed = ("aia_engine.protocol", "aia_engine.data", "aia_engine.errors", "aia_engine.text",
               "aia_engine.limits", "aia_engine.cli", "aia_engine.render", "aia_engine.stats")
    assert [m for m in engine if not m.startswith(allowed)] == []


def run_aia(argv: list[str]) -> tuple[int, str, list[str]]:
    """`aia ARGV` in a fresh interpreter: its exit status, its output and the modules it loaded."""
    code = (
        "import contextlib, io, json, sys\nfrom aia_tui.cli import main\nout = io.StringIO()\n"
        "with contextlib.redirect_stdout(out):\n"
        f"    try:\n        status = main({argv!r})\n    except SystemExit as exc:\n        status = exc.code\n"
        "print(json.dumps([status, out.getvalue(), sorted(sys.modules)]))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    status, out, modules = json.loads(done.stdout.strip().splitlines()[-1])
    return status, out, modules


def test_aia_help_and_aia_sessions_load_neither_torch_nor_pybullet_nor_more_commands_than_they_run(tmp_path):
    from aia_engine.data.session import Session, SessionSpec
    from aia_engine.teach.methods import method

    spec = SessionSpec(task="push_button", method="aia", initial_demos=3)
    Session.create(tmp_path / "listed", spec, method("aia").as_dict(), {"name": "typical"})
    status, out, modules = run_aia(["--help"])
    assert status == 0 and "sessions" in out
    assert [m for m in modules if m.split(".")[0] in HEAVY or m.endswith("_commands")] == []
    status, out, modules = run_aia(["sessions", "--sessions-dir", str(tmp_path)])
    assert status == 0 and "listed" in out and "demonstrations 0/3" in out
    assert [m for m in modules if m.split(".")[0] in HEAVY] == []
    assert [m for m in modules if m.endswith("_commands")] == ["aia_engine.cli.session_commands"]


def test_every_engine_command_is_named_by_its_implementation_and_the_name_resolves():
    """The parsers refer to each command as "aia_engine.cli.X_commands:cmd_..." (common.Command),
    imported only when it runs; a name that does not resolve would fail only then."""
    from aia_engine.cli import build_parser
    from aia_engine.cli.common import Command

    commands = {path: sub.get_default("func") for path, sub in command_parsers(build_parser())}
    commands = {path: func for path, func in commands.items() if func is not None}
    assert ("run",) in commands and ("bench", "sweep") in commands and ("bench",) not in commands
    for path, func in commands.items():
        assert isinstance(func, Command), path
        module, _, name = func.target.partition(":")
        assert module.startswith("aia_engine.cli.") and module.endswith("_commands"), path
        implementation = func.resolve()
        assert (implementation.__module__, implementation.__name__) == (module, name), path


def imports_in_functions(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """The import statements inside function bodies (not those at a module's top, which run on import)."""
    found = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if in_function and isinstance(child, (ast.Import, ast.ImportFrom)):
                found.append(child)
            visit(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    visit(tree, False)
    return found


def test_an_import_inside_a_function_says_why_it_is_not_at_the_top():
    """A module imports what it needs at its top; the few imports left inside functions (an import
    cycle, an optional extra, a light path that must not load what one function needs) each have a
    comment on their line or the line above saying why, so that their number cannot grow unnoticed."""
    counted, unexplained = 0, []
    for path in sorted((ROOT / "aia_engine").rglob("*.py")):
        source = path.read_text()
        lines = source.splitlines()
        for node in imports_in_functions(ast.parse(source, str(path))):
            counted += 1
            line, above = lines[node.lineno - 1], lines[node.lineno - 2].strip()
            if "#" not in line and not above.startswith("#"):
                unexplained.append(f"{path.relative_to(ROOT)}:{node.lineno}: {line.strip()}")
    assert counted > 0  # the walk finds them (aia_engine.data.session's registries, for one)
    assert unexplained == [], (
        "move these imports to the top of their module, or say on the line (or the one above) why "
        "they cannot be there:\n" + "\n".join(unexplained))
