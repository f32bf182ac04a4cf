"""The terminal app's commands: `aia teach` and `aia review`."""

from __future__ import annotations

import argparse
import os
import stat
import sys
from pathlib import Path

from aia_engine.cli.common import CliError, add_spec_options, err_console, existing_dir, output_dir


def needs_terminal(command: str) -> int | None:
    """Exit status 2 with a message when stdin or stdout is not a terminal (the app would draw
    into a pipe for ever); None when both are."""
    if sys.stdin.isatty() and sys.stdout.isatty():
        return None
    which = "standard input" if not sys.stdin.isatty() else "standard output"
    err_console.print(
        f"[bold red]error:[/] `aia {command}` is a terminal app, but its {which} is not a terminal. "
        "Run it in a terminal; without one, `aia sessions` lists sessions and `aia export SESSION` "
        "writes a session's summary.", highlight=False, soft_wrap=True)
    return 2


def session_directory(text: str, doing: str = "review") -> Path:
    """``text`` as an existing session directory, or a CliError naming the path and the fix
    (``doing``: what was asked, for the message)."""
    path = Path(text)
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        problem = "no such directory" if isinstance(exc, FileNotFoundError) else exc.strerror or str(exc)
        raise CliError(f"cannot {doing} {path}: {problem}; `aia sessions` lists the sessions there are") from None
    if not stat.S_ISDIR(mode):
        raise CliError(f"cannot {doing} {path}: it is a file, not a session directory; "
                       "`aia sessions` lists the sessions there are")
    if not (path / "session.json").exists() and not (path / "journal.jsonl").exists():
        raise CliError(f"cannot {doing} {path}: it is not a session (it has no session.json); "
                       "`aia sessions` lists the sessions there are")
    return path


def cmd_teach(args: argparse.Namespace) -> int:
    resume = session_directory(args.resume, "resume") if args.resume else None
    refused = needs_terminal("teach")
    if refused is not None:
        return refused
    from aia_tui.app import run_teach

    options = {k: getattr(args, k) for k in (
        "rounds", "episodes_per_round", "demos", "eval_episodes", "workers", "pretrain_updates", "finetune_epochs", "seed")}
    return run_teach(task=args.task, method=args.method, teacher=args.teacher, graphics=args.graphics,
                     theme=args.theme, sessions_dir=args.sessions_dir, resume=resume, **options)


def cmd_review(args: argparse.Namespace) -> int:
    session = session_directory(args.session) if args.session else None
    refused = needs_terminal("review")
    if refused is not None:
        return refused
    from aia_tui.app import run_review

    return run_review(session, graphics=args.graphics, theme=args.theme, sessions_dir=args.sessions_dir)


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add `teach` and `review`."""
    teach = sub.add_parser("teach", help="the teaching app (the default in a terminal)")
    add_spec_options(teach, defaults=False, overrides={
        "task": {"help": "start directly with this task (and --method)"},
        "teacher": {"help": "keyboard (you, the default) or a simulated profile"},
    })
    teach.add_argument("--resume", metavar="SESSION", help="continue this stopped session at once")
    teach.add_argument("--graphics", default="auto", help="auto | halfblock | sixel | kitty")
    teach.add_argument("--theme", help="a theme from themes/ (default: the one you chose last)")
    teach.add_argument("--sessions-dir", type=output_dir, help="where sessions live")
    teach.set_defaults(func=cmd_teach)

    review = sub.add_parser("review", help="review sessions: rounds, episodes, frame playback")
    review.add_argument("session", nargs="?", help="a session directory (default: the list)")
    review.add_argument("--graphics", default="auto", help="auto | halfblock | sixel | kitty")
    review.add_argument("--theme", help="a theme from themes/")
    review.add_argument("--sessions-dir", type=existing_dir, help="where sessions live")
    review.set_defaults(func=cmd_review)
