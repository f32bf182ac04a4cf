"""The engine's commands of `aia`, the studio's command line.

The `aia` command itself is the app's (``aia_tui.cli``): it adds the terminal app's commands to
these, which know nothing of the app. Without a subcommand `aia` opens the teaching app in a
terminal; with no terminal (or without the app's commands) it records one oracle episode per
task and says how it went.

Each module here (``tasks``, ``policy``, ``teaching``, ``doctor``, ``bench``) only builds its
commands' parsers; the commands themselves are in the ``*_commands`` modules, which import what
they run (torch, the simulator) at their top. A parser names its command by module and function
(``common.Command``), imported when that command runs: building the parser, `aia --help`
included, imports none of them.

Exit status: 0 done, 1 a problem with files or data (a path argument that cannot be used
included), 2 bad usage (unknown names, bad numbers).
"""

from __future__ import annotations

import argparse
import sys

from collections.abc import Callable

from aia_engine import __version__
from aia_engine.cli import bench, doctor, policy, tasks, teaching
from aia_engine.cli.common import Parser, err_console, literal, shown_path
from aia_engine.errors import AiaError

__all__ = ["build_parser", "main"]


AddParsers = Callable[[argparse._SubParsersAction], None]


def build_parser(app_commands: AddParsers | None = None,
                 bench_commands: AddParsers | None = None) -> argparse.ArgumentParser:
    """The `aia` parser, each module adding its own commands (in the order `aia --help` lists
    them); ``app_commands`` and ``bench_commands`` add the app's commands (first) and benchmarks."""
    parser = Parser(prog="aia", description="AIA Teaching Studio")
    parser.add_argument("--version", action="version", version=f"aia {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    if app_commands is not None:
        app_commands(sub)
    for module in (tasks, policy, teaching, doctor):
        module.add_parsers(sub)
    bench_sub = bench.add_parsers(sub)
    if bench_commands is not None:
        bench_commands(bench_sub)
    return parser


def main(argv: list[str] | None = None, parser: argparse.ArgumentParser | None = None) -> int:
    parser = parser or build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            in_terminal = sys.stdin.isatty() and sys.stdout.isatty()
            default = "teach" if in_terminal and "teach" in _commands(parser) else "show"
            args = parser.parse_args([default, *(argv or [])])
        return args.func(args)
    except AiaError as exc:
        err_console.print(f"[bold red]error:[/] {literal(exc)}", highlight=False, soft_wrap=True)
        return 1
    except KeyboardInterrupt:
        err_console.print("interrupted")
        return 130
    except OSError as exc:
        # The last resort: the path arguments were checked, but the disk can change under a command.
        err_console.print(f"[bold red]error:[/] {literal(_os_problem(exc))}", highlight=False, soft_wrap=True)
        return 1


def _commands(parser: argparse.ArgumentParser) -> set[str]:
    return {name for action in parser._subparsers._group_actions for name in action.choices}


def _os_problem(exc: OSError) -> str:
    """An OSError as one line naming the path(s) it is about."""
    what = exc.strerror or str(exc)
    paths = [shown_path(p) for p in (exc.filename, exc.filename2) if p is not None]
    if not paths:
        return what
    return f"cannot use {' -> '.join(paths)}: {what}; check the path and run the command again"
