"""The teaching commands that read, never run: `aia methods`, `sessions` and `export` (their
parsers: aia_engine.cli.teaching). None loads torch; `methods`, `sessions` and the summary
exports not the simulator either."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from rich import box
from rich.table import Table

from aia_engine.cli.common import console, literal
from aia_engine.data.dataset_export import DATASET_FORMATS, dataset_export_command
from aia_engine.data.export import export_command
from aia_engine.data.locations import sessions_dir
from aia_engine.data.partial_evaluation import episodes_so_far
from aia_engine.data.session import Session, SessionError, UnfinishedCreationError
from aia_engine.errors import AiaError
from aia_engine.teach.methods import UnknownMethodError, method, methods


def cmd_methods(args: argparse.Namespace) -> int:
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
            f"{best:.0%}" if best is not None else "-",
            session_stage(spec, state, lambda r: episodes_so_far(session.partial_eval_path(r))),
        )
    console.print(table)
    return 0


def session_stage(spec, state, evaluated_so_far: Callable[[int], int] = lambda round_: 0) -> str:
    """Where a session stands, from its journal: ``finished``, or the first part not yet done
    (a session stopped in round 2's evaluation is there, whatever it trained), with the episodes
    a stopped evaluation of that round has run (``evaluated_so_far``)."""
    if state.finished:
        return "finished"
    if len(state.demos) < spec.initial_demos:
        return f"demonstrations {len(state.demos)}/{spec.initial_demos}"
    if 0 not in state.trained:
        return "pre-training"
    if 0 not in state.evaluated:
        return _evaluation(0, spec, evaluated_so_far)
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
            return _evaluation(r, spec, evaluated_so_far)
    return "all rounds done, not closed (resume to finish)"


def _evaluation(round_: int, spec, evaluated_so_far: Callable[[int], int]) -> str:
    done = evaluated_so_far(round_)
    return f"round {round_} evaluation" + (f" {done}/{spec.eval_episodes}" if done else "")


def cmd_export(args: argparse.Namespace) -> int:
    if args.destination and args.out:
        args.parser.error("give the output once: as DEST or as --out, not both")
    out = args.destination or args.out
    if args.format in DATASET_FORMATS:
        message = dataset_export_command(args.session, args.format, out, args.force)
    else:
        message = export_command(args.session, args.format, out)
    console.print(message, markup=False, highlight=False)
    return 0
