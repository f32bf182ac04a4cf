"""The border between engine and app: the engine package never imports the app, and the light
paths (the app itself, every `aia ... --help`, the session readers) load neither torch nor
pybullet, each checked in a fresh interpreter."""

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


def command_paths(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every command and subcommand of ``parser`` (``("bench", "sweep", "run")``, ...)."""
    paths = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                paths.append((*prefix, name))
                paths += command_paths(sub, (*prefix, name))
    return paths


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
