"""The headless teaching commands: `aia methods`, `run`, `resume`, `sessions` and `export`."""

from __future__ import annotations

import argparse
from pathlib import Path

from aia_engine.cli.common import (
    CliError, console, err_console, literal, method_name, positive_int, seed_int, task_name, teacher_name,
)
from aia_engine.data.atomic import DiskFullError
from aia_engine.data.session import SessionSpec
from aia_engine.errors import AiaError


def cmd_methods(args: argparse.Namespace) -> int:
    from rich.table import Table

    from aia_engine.teach.methods import methods, short_variant

    from rich import box

    table = Table(title="Methods (a method is a configuration)", title_justify="left", box=box.SIMPLE_HEAD)
    for col in ("method", "protocol", "trains on", "alpha", "delay", "standardise"):
        table.add_column(col, no_wrap=True)
    for m in methods().values():
        trains = ["demos"]
        if m.protocol != "none":
            if m.use_agent_steps:
                trains.append("good" if m.use_bad_labels else "agent")
            if m.use_corrections and m.protocol != "evaluative":
                trains.append("corr")
        alpha = f"{m.alpha_value:g}" if m.alpha == "constant" else m.alpha.replace("correction_", "")
        table.add_row(
            m.name, m.protocol, "+".join(trains), alpha if m.use_corrections else "-",
            str(m.delay_truncation), f"{short_variant(m.standardise)} {'demos' if m.length_from_demos else m.length}" if m.standardise else "-",
        )
    console.print(table)
    for m in methods().values():
        console.print(f"[bold]{m.name}[/]: {m.description}", highlight=False)
    return 0


def cmd_sessions(args: argparse.Namespace) -> int:
    from rich.table import Table

    from aia_engine.data.locations import sessions_dir
    from aia_engine.data.session import Session, SessionError, UnfinishedCreationError

    root = sessions_dir(args.sessions_dir)
    table = Table(title=f"Sessions in {literal(root)}", title_justify="left")
    for col in ("session", "task", "method", "teacher", "rounds", "best success", "state"):
        table.add_column(col)
    for path in sorted(p for p in root.glob("*") if p.is_dir()) if root.is_dir() else []:
        try:
            session = Session.open(path)
            state = session.state()
        except UnfinishedCreationError as exc:
            table.add_row(literal(path.name), "", "", "", "", "", f"[yellow]{literal(exc)}[/]")
            continue
        except (SessionError, AiaError) as exc:
            table.add_row(literal(path.name), "", "", "", "", "", f"[red]unreadable: {literal(exc)}[/]")
            continue
        spec = session.spec
        rates = [e.get("success_rate") for e in state.evaluated.values()]
        best = max((r for r in rates if isinstance(r, (int, float))), default=None)
        done = "finished" if state.finished else f"round {max(state.trained, default=-1) + 1} in progress"
        table.add_row(
            literal(path.name), literal(spec.task), literal(spec.method), literal(spec.teacher),
            f"{len([r for r in state.evaluated if r > 0])}/{spec.rounds}",
            f"{best:.0%}" if best is not None else "-", done,
        )
    console.print(table)
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from aia_engine.teach.sessions import create_session, spec_from_options

    spec = spec_from_options(
        args.task, args.method, args.teacher, args.rounds, args.episodes_per_round, args.demos, args.seed,
        args.eval_episodes, args.workers, args.pretrain_updates, args.finetune_epochs,
    )
    try:
        session = create_session(spec, args.session, args.sessions_dir)
    except DiskFullError as exc:
        raise CliError(f"cannot create the session: {exc}; free some space and run it again") from None
    if session.took_over:
        console.print(literal(session.took_over), highlight=False)
    console.print(f"session {literal(session.path)}", highlight=False)
    return _drive(session)


def cmd_resume(args: argparse.Namespace) -> int:
    from aia_engine.data.session import Session

    session = Session.open(Path(args.session))
    console.print(f"resuming {literal(args.session)}", highlight=False)
    return _drive(session)


def cmd_export(args: argparse.Namespace) -> int:
    from aia_engine.data.export import export_command

    console.print(export_command(args.session, args.format, args.out), markup=False, highlight=False)
    return 0


def _drive(session) -> int:
    """Run a session headless with the simulated teacher named in it, printing each round.

    A full disk stops it with a message naming the session: everything saved before stays, and
    `aia resume` carries on once there is space."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from aia_engine.teach.loop import Progress as LoopProgress
    from aia_engine.teach.loop import run_session
    from aia_engine.teach.methods import method
    from aia_engine.teach.simulated import SimulatedHuman, profile

    spec = session.spec
    m = method(spec.method)
    from aia_engine.teach.sessions import KEYBOARD

    if spec.teacher == KEYBOARD:
        raise CliError(f"{session.path} is taught at the keyboard; continue it in the app: `aia teach`, then Resume")
    teacher = SimulatedHuman(profile(spec.teacher), corrects=m.protocol != "evaluative")
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TextColumn("{task.fields[note]}"), TimeElapsedColumn())
    with Progress(*columns, console=err_console) as bars:
        current: dict = {}

        def bar(key, description, total):
            if key not in current:
                current[key] = bars.add_task(description, total=total, note="")
            return current[key]

        def on_episode(r, k, summary):
            bars.update(bar(("teach", r), f"round {r} teaching", spec.episodes_per_round), completed=k + 1,
                        note=f"last: {'success' if summary['success'] else 'failure'}, "
                             f"{summary['interventions']} take-over(s)")

        def on_epoch(r, epoch, loss, val):
            total = spec.finetune_epochs if r > 0 else None
            bars.update(bar(("train", r), f"round {r} training", total), completed=epoch,
                        note=f"loss {loss:.4f}" + (f" val {val:.4f}" if val is not None else ""))

        def on_eval(r, done):
            bars.update(bar(("eval", r), f"round {r} evaluation", spec.eval_episodes), completed=done)

        def on_round(r, summary):
            bars.console.print(_round_table(session, r))

        try:
            run_session(session, teacher, LoopProgress(
                message=lambda text: bars.console.print(literal(text), highlight=False),
                episode_done=on_episode, train_epoch=on_epoch, eval_episode=on_eval, round_done=on_round,
            ))
        except DiskFullError as exc:
            raise CliError(
                f"session {session.path} stopped: {exc}. Everything saved before is intact; free some space, "
                f"then carry on with `aia resume {session.path}`"
            ) from None
    console.print(f"session {literal(session.path)} finished", highlight=False)
    return 0


def _round_table(session, round_: int):
    from rich.table import Table

    from aia_engine.teach.report import round_record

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


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add `methods`, `run`, `resume`, `sessions` and `export`."""
    meth = sub.add_parser("methods", help="list the methods and what each sets")
    meth.set_defaults(func=cmd_methods)

    run = sub.add_parser("run", help="run a teaching session headless with a simulated teacher")
    run.add_argument("--task", type=task_name, required=True)
    run.add_argument("--method", type=method_name, required=True)
    run.add_argument("--rounds", type=positive_int, default=SessionSpec.rounds)
    run.add_argument("--episodes-per-round", type=positive_int, default=SessionSpec.episodes_per_round)
    run.add_argument("--teacher", type=teacher_name, default=SessionSpec.teacher,
                     help="simulated teacher profile")
    run.add_argument("--seed", type=seed_int, default=SessionSpec.seed)
    run.add_argument("--demos", type=positive_int, default=SessionSpec.initial_demos,
                     help="initial demonstrations")
    run.add_argument("--eval-episodes", type=positive_int, default=SessionSpec.eval_episodes)
    run.add_argument("--workers", type=positive_int, default=SessionSpec.eval_workers,
                     help="evaluation worker processes")
    run.add_argument("--pretrain-updates", type=positive_int, default=SessionSpec.pretrain_updates)
    run.add_argument("--finetune-epochs", type=positive_int, default=SessionSpec.finetune_epochs)
    run.add_argument("--session", help="session directory (default: a new one under the sessions directory)")
    run.add_argument("--sessions-dir", help="where sessions live (default: see `aia sessions`)")
    run.set_defaults(func=cmd_run)

    resume = sub.add_parser("resume", help="continue a stopped session")
    resume.add_argument("session", help="session directory")
    resume.set_defaults(func=cmd_resume)

    sess = sub.add_parser("sessions", help="list sessions")
    sess.add_argument("--sessions-dir", help="where sessions live (default: $AIA_SESSIONS_DIR, a checkout's sessions/, or the user data directory)")
    sess.set_defaults(func=cmd_sessions)

    from aia_engine.data.export import FORMATS

    exp = sub.add_parser("export", help="write a session's summary as Markdown, HTML, JSON or CSV")
    exp.add_argument("session", help="session directory")
    exp.add_argument("--format", default="md", choices=FORMATS, help="md | html | json | csv (default md)")
    exp.add_argument("--out", help="file, or an existing directory (default SESSION/export/summary.FORMAT)")
    exp.set_defaults(func=cmd_export)
