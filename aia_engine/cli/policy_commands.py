"""The policy commands: `aia train` and `aia eval` (their parsers: aia_engine.cli.policy).
They load torch and the simulator."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from aia_engine.cli.common import CliError, _write_json, console, err_console, literal
from aia_engine.policy.checkpoint import clone_policy, load_checkpoint, save_checkpoint
from aia_engine.policy.config import TrainConfig
from aia_engine.policy.evaluate import evaluate
from aia_engine.policy.fit import fit_policy, load_episode_dirs


def cmd_train(args: argparse.Namespace) -> int:
    episodes = load_episode_dirs([Path(d) for d in args.episodes])
    tasks = sorted({ep.task for ep in episodes})
    if len(tasks) != 1:
        raise CliError(f"the episodes mix tasks ({', '.join(tasks)}); train one task at a time")
    init = None
    if args.init:
        init = load_checkpoint(Path(args.init))
        if init.info.get("task") not in (None, tasks[0]):
            raise CliError(f"{args.init} was trained on {init.info['task']}, not {tasks[0]}")
    config = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed)
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total} epochs"),
               TextColumn("{task.fields[loss]}"), TimeElapsedColumn())
    with Progress(*columns, console=err_console) as progress:
        bar = progress.add_task("training", total=args.epochs, loss="")

        def report(epoch, loss, val):
            text = f"loss {loss:.4f}" + (f"  val {val:.4f}" if val is not None else "")
            progress.update(bar, completed=epoch, loss=text)

        checkpoint, result = fit_policy(
            episodes, config, init=clone_policy(init.policy) if init else None,
            norms=(init.proprio_norm, init.action_norm) if init else None,
            val_fraction=args.val_fraction, progress=report,
        )
    save_checkpoint(checkpoint, Path(args.out))
    val = f", validation loss {result.val_loss[-1]:.4f}" if result.val_loss else ""
    console.print(
        f"wrote {literal(args.out)}: {len(episodes)} episodes, {result.epochs} epochs in {result.seconds:.1f} s "
        f"({result.frames_per_second:.0f} frames/s), training loss {result.train_loss[-1]:.4f}{val}"
    )
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    if (args.checkpoint is None) == (not args.oracle):
        raise CliError("give a CHECKPOINT file, or --oracle to evaluate the task's oracle")
    exclude: set[int] = set()
    task = args.task
    if args.checkpoint:
        ck = load_checkpoint(Path(args.checkpoint))
        trained_on = ck.info.get("task")
        task = task or trained_on
        if trained_on and task != trained_on:
            raise CliError(f"{args.checkpoint} was trained on {trained_on}, not {task}")
        exclude = ck.training_seeds
    if task is None:
        raise CliError("--task is needed (the checkpoint does not say which task it learned)")
    with Progress(console=err_console) as progress:
        bar = progress.add_task(f"evaluating on {literal(task)}", total=args.episodes)
        report = evaluate(
            task, Path(args.checkpoint) if args.checkpoint else None, args.episodes,
            seed=args.seed, workers=args.workers, exclude_seeds=exclude,
            progress=lambda _: progress.advance(bar),
        )
    lo, hi = report.interval
    table = Table(title=f"{literal(task)}: {literal(args.checkpoint or 'oracle')}", title_justify="left")
    table.add_column("stage")
    table.add_column("cumulative success", justify="right")
    for i, (name, rate) in enumerate(zip(report.stage_names, report.stage_rates), 1):
        table.add_row(f"{i}. {literal(name)}", f"{rate:.0%}")
    console.print(table)
    console.print(
        f"success {report.success_rate:.0%} (95% interval {lo:.0%}-{hi:.0%}) over {report.episodes} "
        f"episodes, mean length {report.mean_length:.1f} steps, {report.seconds:.1f} s with "
        f"{report.workers} worker(s)"
    )
    _write_json(args.json, report.as_dict())
    return 0
