"""The headless teaching commands: `aia methods`, `run`, `resume`, `sessions` and `export`."""

from __future__ import annotations

import argparse
from pathlib import Path

from aia_engine.cli.common import (
    CliError, add_spec_options, console, err_console, existing_dir, literal, output_dir, output_file_or_dir,
    spec_from_args, teacher_name,
)
from aia_engine.data.atomic import DiskFullError
from aia_engine.errors import AiaError


SESSION_WINS = "--session wins over --sessions-dir, which is then not used"


def cmd_methods(args: argparse.Namespace) -> int:
    from rich.table import Table

    from aia_engine.teach.methods import methods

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
            str(m.delay_truncation), m.standardisation_label(),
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
            session = Session.open(path, check_names=False)  # listed, not run: no simulator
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
        table.add_row(
            literal(path.name), literal(spec.task), literal(spec.method), literal(spec.teacher),
            f"{len([r for r in state.evaluated if r > 0])}/{spec.rounds}",
            f"{best:.0%}" if best is not None else "-", session_stage(spec, state),
        )
    console.print(table)
    return 0


def session_stage(spec, state) -> str:
    """Where a session stands, from its journal: ``finished``, or the first part not yet done
    (a session stopped in round 2's evaluation is there, whatever it trained)."""
    from aia_engine.teach.methods import UnknownMethodError, method

    if state.finished:
        return "finished"
    if len(state.demos) < spec.initial_demos:
        return f"demonstrations {len(state.demos)}/{spec.initial_demos}"
    if 0 not in state.trained:
        return "pre-training"
    if 0 not in state.evaluated:
        return "round 0 evaluation"
    try:
        rounds = spec.rounds if method(spec.method).protocol != "none" else 0
    except UnknownMethodError:
        rounds = spec.rounds
    for r in range(1, rounds + 1):
        taught = sum(1 for (round_, _) in state.episodes if round_ == r)
        if taught < spec.episodes_per_round:
            return f"round {r} teaching {taught}/{spec.episodes_per_round}"
        if r not in state.trained:
            return f"round {r} retraining"
        if r not in state.evaluated:
            return f"round {r} evaluation"
    return "all rounds done, not closed (resume to finish)"


def cmd_run(args: argparse.Namespace) -> int:
    from aia_engine.teach.sessions import create_session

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
    from aia_engine.data.session import Session

    session = Session.open(Path(args.session))
    console.print(f"resuming {literal(args.session)}", highlight=False)
    return _drive(session)


def cmd_export(args: argparse.Namespace) -> int:
    from aia_engine.data.dataset_export import DATASET_FORMATS, dataset_export_command
    from aia_engine.data.export import export_command

    if args.destination and args.out:
        args.parser.error("give the output once: as DEST or as --out, not both")
    out = args.destination or args.out
    if args.format in DATASET_FORMATS:
        message = dataset_export_command(args.session, args.format, out, args.force)
    else:
        message = export_command(args.session, args.format, out)
    console.print(message, markup=False, highlight=False)
    return 0


def _drive(session) -> int:
    """Run a session headless with the simulated teacher named in it, printing each round.

    A full disk stops it with a message naming the session: everything saved before stays, and
    `aia resume` carries on once there is space."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from aia_engine.teach.loop import Progress as LoopProgress
    from aia_engine.teach.loop import run_session
    from aia_engine.teach.simulated import KeyboardSessionError, teacher_for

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
    add_spec_options(run, required=("task", "method"),
                     overrides={"teacher": {"type": teacher_name, "help": "simulated teacher profile (default %(default)s)"}})
    run.add_argument("--session", type=output_dir, help=f"session directory, used as given: {SESSION_WINS} "
                     "(default: a new one under the sessions directory)")
    run.add_argument("--sessions-dir", type=output_dir,
                     help="where the new session is made when --session is not given (default: see `aia sessions`)")
    run.set_defaults(func=cmd_run)

    resume = sub.add_parser("resume", help="continue a stopped session")
    resume.add_argument("session", type=existing_dir, help="session directory")
    resume.set_defaults(func=cmd_resume)

    sess = sub.add_parser("sessions", help="list sessions")
    sess.add_argument("--sessions-dir", type=existing_dir, help="where sessions live (default: $AIA_SESSIONS_DIR, a checkout's sessions/, or the user data directory)")
    sess.set_defaults(func=cmd_sessions)

    from aia_engine.data.dataset_export import DATASET_FORMATS
    from aia_engine.data.export import FORMATS

    exp = sub.add_parser(
        "export", help="write a session's summary (Markdown, HTML, JSON, CSV) or its episodes as "
        "training data (LeRobot, robomimic)",
    )
    exp.add_argument("session", type=existing_dir, help="session directory")
    exp.add_argument("destination", nargs="?", metavar="DEST", type=output_file_or_dir, help="where to write, as --out")
    exp.add_argument("--format", default="md", choices=(*FORMATS, *DATASET_FORMATS),
                     help="md | html | json | csv: the summary (default md); lerobot: a LeRobot dataset "
                     "directory; robomimic: a robomimic HDF5 file")
    exp.add_argument("--out", type=output_file_or_dir, help="file, or an existing directory (default SESSION/export/summary.FORMAT, "
                     "SESSION/export/lerobot, SESSION/export/robomimic.hdf5); for lerobot, the dataset directory")
    exp.add_argument("--force", action="store_true",
                     help="lerobot, robomimic: replace an existing file or an earlier export's directory")
    exp.set_defaults(func=cmd_export, parser=exp)
    _parse_intermixed(exp)


def _parse_intermixed(parser: argparse.ArgumentParser) -> None:
    """Let positionals follow options: `aia export SESSION --format lerobot DIR` reads DIR as
    DEST. On its own argparse binds an optional positional in the first run of positionals
    (SESSION), leaving DIR unrecognised; intermixed parsing collects them all first."""
    plain = parser.parse_known_args
    inside = False

    def parse_known_args(args=None, namespace=None):
        nonlocal inside
        if inside:  # parse_known_intermixed_args parses twice through this method
            return plain(args, namespace)
        inside = True
        try:
            return parser.parse_known_intermixed_args(args, namespace)
        finally:
            inside = False

    parser.parse_known_args = parse_known_args
