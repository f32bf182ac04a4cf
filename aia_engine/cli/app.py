"""The terminal app's commands: `aia teach` and `aia review`."""

from __future__ import annotations

import argparse

from aia_engine.cli.common import add_spec_options, output_dir


def cmd_teach(args: argparse.Namespace) -> int:
    from aia_tui.app import run_teach

    options = {k: getattr(args, k) for k in (
        "rounds", "episodes_per_round", "demos", "eval_episodes", "workers", "pretrain_updates", "finetune_epochs", "seed")}
    return run_teach(task=args.task, method=args.method, teacher=args.teacher, graphics=args.graphics,
                     theme=args.theme, sessions_dir=args.sessions_dir, **options)


def cmd_review(args: argparse.Namespace) -> int:
    from aia_tui.app import run_review

    return run_review(args.session, graphics=args.graphics, theme=args.theme, sessions_dir=args.sessions_dir)


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add `teach` and `review`."""
    teach = sub.add_parser("teach", help="the teaching app (the default in a terminal)")
    add_spec_options(teach, defaults=False, overrides={
        "task": {"help": "start directly with this task (and --method)"},
        "teacher": {"help": "keyboard (you, the default) or a simulated profile"},
    })
    teach.add_argument("--graphics", default="auto", help="auto | halfblock | sixel | kitty")
    teach.add_argument("--theme", help="a theme from themes/ (default: the one you chose last)")
    teach.add_argument("--sessions-dir", type=output_dir, help="where sessions live")
    teach.set_defaults(func=cmd_teach)

    review = sub.add_parser("review", help="review sessions: rounds, episodes, frame playback")
    review.add_argument("session", nargs="?", help="a session directory (default: the list)")
    review.add_argument("--graphics", default="auto", help="auto | halfblock | sixel | kitty")
    review.add_argument("--theme", help="a theme from themes/")
    review.add_argument("--sessions-dir", help="where sessions live")
    review.set_defaults(func=cmd_review)
