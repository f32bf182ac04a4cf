"""`aia`: the studio's command line.

Without a subcommand it opens the teaching app in a terminal (and, with no terminal, records
one oracle episode per task and says how it went).
Exit status: 0 done, 1 a problem with files or data (a path argument that cannot be used
included), 2 bad usage (unknown names, bad numbers).
"""

from __future__ import annotations

import argparse
import sys

from aia_engine.cli import app, bench, doctor, policy, tasks, teaching
from aia_engine.cli.common import Parser, err_console, literal, shown_path
from aia_engine.errors import AiaError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The `aia` parser, each module adding its own commands (in the order `aia --help` lists them)."""
    parser = Parser(prog="aia", description="AIA Teaching Studio")
    from aia_engine import __version__

    parser.add_argument("--version", action="version", version=f"aia {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in (app, tasks, policy, teaching, doctor, bench):
        module.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            default = "teach" if sys.stdin.isatty() and sys.stdout.isatty() else "show"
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


def _os_problem(exc: OSError) -> str:
    """An OSError as one line naming the path(s) it is about."""
    what = exc.strerror or str(exc)
    paths = [shown_path(p) for p in (exc.filename, exc.filename2) if p is not None]
    if not paths:
        return what
    return f"cannot use {' -> '.join(paths)}: {what}; check the path and run the command again"
