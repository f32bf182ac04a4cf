"""`aia`: the studio's command line, the engine's commands with the app's beside them.

The engine's command line (``aia_engine.cli``) knows nothing of the app; this module is the
``aia`` command: it adds the terminal app's commands (`aia teach`, `aia review`) and the
benchmark that measures the app's own client (`aia bench latency`), then runs what was asked.
Without a subcommand it opens the teaching app in a terminal (and, with no terminal, records one
oracle episode per task and says how it went).
"""

from __future__ import annotations

import argparse
import os
import stat
import sys
from pathlib import Path

from aia_engine import cli as engine_cli
from aia_engine import limits
from aia_engine.cli.common import (
    CliError, _write_json, add_spec_options, console, count, err_console, existing_dir, output_dir,
    positive_float, task_name,
)
from aia_tui.colour import CHOICES as COLOUR_CHOICES

__all__ = ["build_parser", "main"]

COLOR_HELP = ("truecolor, 256 or auto (COLORTERM decides; ssh does not forward it); "
              "default: the one you chose last, else auto")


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
                     theme=args.theme, sessions_dir=args.sessions_dir, resume=resume, color=args.color, **options)


def cmd_review(args: argparse.Namespace) -> int:
    session = session_directory(args.session) if args.session else None
    refused = needs_terminal("review")
    if refused is not None:
        return refused
    from aia_tui.app import run_review

    return run_review(session, graphics=args.graphics, theme=args.theme, sessions_dir=args.sessions_dir,
                      color=args.color)


def cmd_bench_latency(args: argparse.Namespace) -> int:
    from aia_tui.latency import measure_key_latency

    r = measure_key_latency(presses=args.presses, task=args.task, speed=args.speed, progress=err_console.print)
    console.print(
        f"key press -> engine applying the motion, {r.get('presses', args.presses)} presses: median "
        f"{r['median_ms']:.1f} ms, p90 {r['p90_ms']:.1f} ms, max {r['max_ms']:.1f} ms (goal <= {r['goal_ms']} ms)"
    )
    _write_json(args.json, r)
    return 0


def add_app_parsers(sub: argparse._SubParsersAction) -> None:
    """Add `teach` and `review`."""
    teach = sub.add_parser("teach", help="the teaching app (the default in a terminal)")
    add_spec_options(teach, defaults=False, overrides={
        "task": {"help": "start directly with this task (and --method)"},
        "teacher": {"help": "keyboard (you, the default) or a simulated profile"},
    })
    teach.add_argument("--resume", metavar="SESSION", help="continue this stopped session at once")
    add_display_options(teach, theme_help="a theme from themes/ (default: the one you chose last)")
    teach.add_argument("--sessions-dir", type=output_dir, help="where sessions live")
    teach.set_defaults(func=cmd_teach)

    review = sub.add_parser("review", help="review sessions: rounds, episodes, frame playback")
    review.add_argument("session", nargs="?", help="a session directory (default: the list)")
    add_display_options(review, theme_help="a theme from themes/")
    review.add_argument("--sessions-dir", type=existing_dir, help="where sessions live")
    review.set_defaults(func=cmd_review)


def add_display_options(parser: argparse.ArgumentParser, theme_help: str) -> None:
    """How the app draws: the camera graphics, the theme and the colours."""
    parser.add_argument("--graphics", default="auto", help="auto | halfblock | sixel | kitty")
    parser.add_argument("--theme", help=theme_help)
    parser.add_argument("--color", choices=COLOUR_CHOICES, help=COLOR_HELP)


def add_app_bench_parsers(bench_sub: argparse._SubParsersAction) -> None:
    """Add `bench latency`: it measures through the app's client."""
    lat = bench_sub.add_parser("latency", help="key press to the engine applying the motion")
    lat.add_argument("--presses", type=count(limits.MAX_BENCH_REPEATS), default=60,
                     help=f"1-{limits.MAX_BENCH_REPEATS}")
    lat.add_argument("--task", type=task_name, default="push_button")
    lat.add_argument("--speed", type=positive_float, default=1.0)
    lat.add_argument("--json", help="also write the figures to this JSON file")
    lat.set_defaults(func=cmd_bench_latency)


def build_parser() -> argparse.ArgumentParser:
    return engine_cli.build_parser(app_commands=add_app_parsers, bench_commands=add_app_bench_parsers)


def main(argv: list[str] | None = None) -> int:
    return engine_cli.main(argv, build_parser())


if __name__ == "__main__":
    sys.exit(main())
