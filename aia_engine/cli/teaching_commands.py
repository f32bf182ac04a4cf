"""The teaching commands that run a session headless: `aia run` and `aia resume` (their parsers:
aia_engine.cli.teaching). They load torch and the simulator."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from aia_engine.cli.common import CliError, console, err_console, literal, spec_from_args
from aia_engine.cli.teaching import SESSION_WINS
from aia_engine.data.atomic import DiskFullError
from aia_engine.data.session import Session
from aia_engine.teach.loop import Progress as LoopProgress
from aia_engine.teach.loop import run_session
from aia_engine.teach.report import round_record
from aia_engine.teach.sessions import create_session
from aia_engine.teach.simulated import KeyboardSessionError, teacher_for


def cmd_run(args: argparse.Namespace) -> int:
    spec = spec_from_args(args)
    if args.session and args.sessions_dir:
        err_console.print(f"note: {SESSION_WINS}; the session is {literal(args.session)}", highlight=False,
                          soft_wrap=True)
    try:
        session = create_session(spec, args.session, args.sessions_dir)
    except DiskFullError as exc:
        raise CliError(f"cannot create the session: {exc}; free some space and run it again") from None
    if session.took_over:
        console.print(literal(session.took_over), highlight=False)
    console.print(f"session {literal(session.path)}", highlight=False)
    return _drive(session)


def cmd_resume(args: argparse.Namespace) -> int:
    session = Session.open(Path(args.session))
    console.print(f"resuming {literal(args.session)}", highlight=False)
    return _drive(session)


def _drive(session) -> int:
    """Run a session headless with the simulated teacher named in it, printing each round.

    A full disk stops it with a message naming the session: everything saved before stays, and
    `aia resume` carries on once there is space."""
    spec = session.spec
    try:
        teacher = teacher_for(spec)
    except KeyboardSessionError as exc:
        raise CliError(f"{session.path}: {exc}") from None
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TextColumn("{task.fields[note]}"), TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn())
    with Progress(*columns, console=err_console) as bars:
        current: dict = {}
        totals: dict = {}  # (phase, round) -> its total, as the loop announced it

        def bar(key, description, total):
            if key not in current:
                current[key] = bars.add_task(description, total=total, note="")
            return current[key]

        def on_phase(name, r, total):
            totals[(name, r)] = total

        def on_demo(done, total):
            bars.update(bar(("demos", 0), "demonstrations", total), completed=done)

        def on_episode(r, k, summary):
            bars.update(bar(("teach", r), f"round {r} teaching", spec.episodes_per_round), completed=k + 1,
                        note=f"last: {'success' if summary['success'] else 'failure'}, "
                             f"{summary['interventions']} take-over(s)")

        def on_epoch(r, epoch, loss, val):
            total = totals.get(("training", r))
            bars.update(bar(("train", r), f"round {r} training", total), completed=epoch,
                        note=f"loss {loss:.4f}" + (f" val {val:.4f}" if val is not None else ""))

        def on_eval(r, done):
            bars.update(bar(("eval", r), f"round {r} evaluation", spec.eval_episodes), completed=done)

        def on_round(r, summary):
            bars.console.print(_round_table(session, r))

        try:
            run_session(session, teacher, LoopProgress(
                message=lambda text: bars.console.print(literal(text), highlight=False),
                phase=on_phase, demo_recorded=on_demo, episode_done=on_episode, train_epoch=on_epoch, eval_episode=on_eval, round_done=on_round,
            ))
        except DiskFullError as exc:
            raise CliError(
                f"session {session.path} stopped: {exc}. Everything saved before is intact; free some space, "
                f"then carry on with `aia resume {session.path}`"
            ) from None
    console.print(f"session {literal(session.path)} finished", highlight=False)
    return 0


def _round_table(session, round_: int):
    rec = round_record(session, round_)
    table = Table(title=f"Round {round_}", title_justify="left", show_header=True)
    table.add_column("measure")
    table.add_column("value", justify="right")
    lo, hi = rec["interval95"]
    table.add_row("success", f"{rec['success_rate']:.0%} ({lo:.0%}-{hi:.0%}, {rec['eval_episodes']} episodes)")
    for name, rate in zip(rec["stage_names"], rec["stage_rates"]):
        table.add_row(f"  {name}", f"{rate:.0%}")
    if round_ > 0:
        c = rec["counts"]
        table.add_row("N_pos / N_neg / N_cor", f"{c['n_pos']} / {c['n_neg']} / {c['n_cor']}")
        table.add_row("F_cor", f"{rec['f_cor']:.3f}" if rec["f_cor"] is not None else "-")
        table.add_row("alpha", f"{rec['alpha']:.2f}")
        table.add_row("interventions per episode", f"{rec['interventions_per_episode']:.2f}")
    table.add_row("retrain time", f"{rec['train_seconds']:.0f} s")
    table.add_row("eval time", f"{rec['eval_seconds']:.0f} s")
    return table
