"""What every command shares: the consoles, CliError, argument types and small helpers."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rich.console import Console

from aia_engine.errors import AiaError

# Piped output (files, logs, tests) gets room for the tables instead of Rich's 80 columns.
console = Console(width=None if sys.stdout.isatty() else 132)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 132)


class CliError(AiaError):
    """A problem the user can fix; the message says what and how. Exit status 1."""


def literal(text: object) -> str:
    """Untrusted text (names, notes, labels, paths, messages) as Rich markup that prints it as it
    is: control characters shown as escapes (\\x1b), square brackets never read as tags."""
    from rich.markup import escape

    from aia_engine.text import visible

    return escape(visible(text))


# -- argument types ------------------------------------------------------------------------


def positive_int(text: str) -> int:
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return value


def count(upper: int, lowest: int = 1):
    """An argparse type: a whole number from ``lowest`` to ``upper`` (a bound from
    ``aia_engine.limits``), so a typo cannot start a run that exhausts the machine."""

    def parse(text: str) -> int:
        value = _int(text)
        if not lowest <= value <= upper:
            raise argparse.ArgumentTypeError(
                f"must be a whole number >= {lowest} and <= {upper}, got {text!r}"
            )
        return value

    return parse


def seed_int(text: str) -> int:
    value = _int(text)
    if not 0 <= value < 2**31:
        raise argparse.ArgumentTypeError(f"a seed must be between 0 and 2147483647, got {text!r}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 0 and below 1, got {text!r}")
    return value


def method_name(text: str) -> str:
    from aia_engine.teach.methods import methods

    if text not in methods():
        raise argparse.ArgumentTypeError(f"unknown method {text!r}; valid methods: {', '.join(methods())}")
    return text


def teacher_name(text: str) -> str:
    from aia_engine.teach.simulated import PROFILES

    if text not in PROFILES:
        raise argparse.ArgumentTypeError(f"unknown teacher profile {text!r}; valid profiles: {', '.join(PROFILES)}")
    return text


def task_name(text: str) -> str:
    from aia_engine.tasks.registry import task_names

    if text not in task_names():
        raise argparse.ArgumentTypeError(
            f"unknown task {text!r}; valid tasks: {', '.join(task_names())}"
        )
    return text


def _all_tasks() -> list[str]:
    from aia_engine.tasks.registry import task_names

    return task_names()


def _write_json(path: str | None, data: dict) -> None:
    if path:
        from aia_engine.data.atomic import write_bytes_atomic

        write_bytes_atomic(Path(path), (json.dumps(data, indent=2) + "\n").encode())
        console.print(f"wrote {path}")


def _paper_results() -> dict | None:
    """The paper's figures from ../shared/reference, when this checkout sits beside it."""
    path = Path(__file__).resolve().parents[3] / "shared" / "reference" / "paper_results.json"
    return json.loads(path.read_text()) if path.exists() else None
