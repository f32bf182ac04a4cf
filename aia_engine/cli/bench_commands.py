"""The benchmarks that measure and run: `aia bench step`, `oracle`, `policy`, `eval`, `retrain`,
`pretrain`, and the sweeps `sweep` and `scaling` (their parsers: aia_engine.cli.bench). They load
torch and the simulator."""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
from rich.markup import escape
from rich.progress import Progress
from rich.table import Table

from aia_engine import limits
from aia_engine.bench.evaluation import measure_eval_scaling
from aia_engine.bench.oracle import PERTURB_RANGE, check_oracle
from aia_engine.bench.policy import measure_inference, measure_throughput
from aia_engine.bench.retrain import measure_pretrain, measure_retrain
from aia_engine.bench.step import PARTS, measure_step_cost
from aia_engine.bench.sweep.config import Overrides, SweepConfigError, load_sweep
from aia_engine.bench.sweep.estimate import estimate
from aia_engine.bench.sweep.executors import import_ray, make_executor
from aia_engine.bench.sweep.plan import plan_sweep
from aia_engine.bench.sweep.run import cell_resources, run_sweep
from aia_engine.bench.sweep.scaling import measure_scaling
from aia_engine.bench.sweep.store import SweepStore
from aia_engine.cli.common import _say, _write_json, console, err_console
from aia_engine.policy.checkpoint import Checkpoint, save_checkpoint
from aia_engine.policy.network import ConvLSTMPolicy
from aia_engine.policy.normalise import Normaliser
from aia_engine.tasks.registry import task_names
from aia_engine.teach.loop import Resources


def cmd_bench_step(args: argparse.Namespace) -> int:
    tasks = args.task or task_names()
    rows = []
    table = Table(title=f"Median cost per control step, ms ({args.steps} steps per task)", title_justify="left")
    for col in ("task", "cameras", *PARTS, "total"):
        table.add_column(col, justify="left" if col in ("task", "cameras") else "right", no_wrap=True)
    for task in tasks:
        for scene in (False, True):
            cost = measure_step_cost(task, steps=args.steps, scene_camera=scene, seed=args.seed)
            label = "wrist + scene" if scene else "wrist"
            rows.append({**cost.as_dict(), "cameras": label})
            ms = cost.median_ms
            table.add_row(task, label, *(f"{ms[p]:.2f}" for p in (*PARTS, "total")))
    console.print(table)
    _write_json(args.json, {"steps_per_task": args.steps, "results": rows})
    return 0


def cmd_bench_oracle(args: argparse.Namespace) -> int:
    tasks = args.task or task_names()
    reports = []
    with Progress(console=err_console) as progress:
        for task in tasks:
            bar = progress.add_task(task, total=args.episodes)
            reports.append(
                check_oracle(task, args.episodes, args.seed, lambda: progress.advance(bar), args.teacher)
            )
    who = "Oracle" if args.teacher is None else f"The {args.teacher} teacher's proactive demonstrations"
    table = Table(
        title=f"{who} over {args.episodes} held-out scenes (benchmark seed {args.seed}; "
        f"perturbed: {PERTURB_RANGE[0]}-{PERTURB_RANGE[1]} random actions first)",
        title_justify="left",
    )
    for col in ("task", "success", "perturbed success", "median length", "min", "max", "limit", "s/demo"):
        table.add_column(col, justify="left" if col == "task" else "right", no_wrap=col == "task")
    for r in reports:
        table.add_row(
            r.task, f"{r.success_rate:.0%}", f"{r.perturbed_success_rate:.0%}",
            f"{r.median_length:.0f}", str(r.min_length), str(r.max_length), str(r.max_steps),
            "–" if r.demo_seconds is None else f"{r.demo_seconds:.1f}",
        )
    console.print(table)
    _write_json(args.json, {"episodes": args.episodes, "seed": args.seed, "demonstrator": args.teacher or "oracle",
                            "results": [r.as_dict() for r in reports]})
    return 0


def cmd_bench_policy(args: argparse.Namespace) -> int:
    result = measure_throughput(batch_size=16, steps=150, repeats=args.repeats)
    console.print(
        f"training, batch 16x150, median of {args.repeats}: naive reference loop "
        f"{result.naive_frames_per_s:.0f} frames/s, project {result.project_frames_per_s:.0f} "
        f"frames/s, ratio {result.ratio:.2f}x"
    )
    bound = ", ".join(f"{k.replace('_', ' ')} {v:.0f}" for k, v in result.conv_bound_frames_per_s.items())
    console.print(
        f"the convolutions alone (forward + backward), frames/s: {bound}: no step of this network "
        f"can beat {result.bound_ratio:.2f}x the naive loop with these kernels"
    )
    inference = measure_inference()
    console.print(
        f"inference per control step (1 thread): median {inference['median_ms']:.2f} ms, "
        f"p90 {inference['p90_ms']:.2f} ms over {inference['steps']} steps"
    )
    _write_json(args.json, {"training": result.as_dict(), "inference": inference})
    return 0


def cmd_bench_eval(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        checkpoint = Path(args.checkpoint) if args.checkpoint else _untrained_checkpoint(Path(tmp), args.task)
        result = measure_eval_scaling(args.task, checkpoint, episodes=args.episodes)
    one, two = result["runs"][1], result["runs"][2]
    console.print(
        f"{args.task}, {args.episodes} episodes: 1 worker {one['episodes_per_s']:.2f} episodes/s, "
        f"2 workers {two['episodes_per_s']:.2f} episodes/s, speed-up {result['speedup']:.2f}x"
    )
    _write_json(args.json, result)
    return 0


def cmd_bench_retrain(args: argparse.Namespace) -> int:
    r = measure_retrain(args.task, short_epochs=args.epochs, long_factor=args.long_factor, method=args.method)
    short, long = r["runs"]["short"], r["runs"]["long"]
    console.print(
        f"{r['task']}: fine-tuning on {r['episodes']['demos']} demonstrations + "
        f"{r['episodes']['teaching']} new episodes ({r['frames']} frames): {short['epochs']} epochs in "
        f"{short['seconds']:.0f} s, validation loss {short['val_loss']:.4f}; {long['epochs']} epochs in "
        f"{long['seconds']:.0f} s, {long['val_loss']:.4f}; short/long {r['short_vs_long']:.3f} "
        f"(before fine-tuning {r['val_loss_before']:.4f})"
    )
    _write_json(args.json, r)
    return 0


def cmd_bench_pretrain(args: argparse.Namespace) -> int:
    def on_point(point: dict) -> None:
        console.print(f"  after {point['updates']:>5} updates ({point['seconds']:>6.0f} s): training loss "
                      f"{point['train_loss']:.4f}, validation loss {point['val_loss']:.4f}", highlight=False)

    r = measure_pretrain(args.task, updates=args.updates, long_factor=args.long_factor, method=args.method,
                         seed=args.seed, on_point=on_point)
    short, long = r["runs"]["short"], r["runs"]["long"]
    console.print(
        f"{r['task']}: pre-training on {r['episodes']['demos']} demonstrations as {r['method']} processes them "
        f"({r['frames']} frames, batches of {r['batch_size']}, {r['frames_per_s']:.0f} frames/s): "
        f"{short['updates']} updates in {short['seconds']:.0f} s, validation loss {short['val_loss']:.4f}; "
        f"{long['updates']} updates in {long['seconds']:.0f} s, {long['val_loss']:.4f}; "
        f"short/long {r['short_vs_long']:.3f}"
    )
    for b in r["budgets"]:
        console.print(f"  {b['updates']:>5} updates ({b['seconds']:>6.0f} s): validation loss {b['val_loss']:.4f}, "
                      f"{b['ratio']:.3f} of {b['twice']} updates'")
    _write_json(args.json, r)
    return 0


def _untrained_checkpoint(directory: Path, task: str) -> Path:
    identity = Normaliser(np.zeros(8, np.float32), np.full(8, 0.02, np.float32))
    path = directory / "untrained.safetensors"
    save_checkpoint(Checkpoint(ConvLSTMPolicy(), identity, identity, {"task": task}), path)
    return path


# -- sweeps --------------------------------------------------------------------------------

SWEEP_SETTINGS = (
    "demos", "rounds", "episodes_per_round", "eval_episodes", "teacher", "pretrain_updates",
    "finetune_epochs",
)


def _usage_error(text: str) -> int:
    err_console.print(f"[bold red]error:[/] {escape(text)}", highlight=False, soft_wrap=True)
    return 2


def _load_sweep(args: argparse.Namespace):
    """The sweep named on the command line, with the command line's overrides."""
    settings = {k: getattr(args, k) for k in SWEEP_SETTINGS if getattr(args, k) is not None}
    return load_sweep(
        args.sweep,
        Overrides(tasks=args.tasks, methods=args.methods, seeds=args.seeds, settings=settings),
    )


def cmd_bench_sweep(args: argparse.Namespace) -> int:
    try:
        sweep = _load_sweep(args)
    except SweepConfigError as exc:
        return _usage_error(str(exc))
    if args.ray_address and args.executor != "ray":
        return _usage_error("--ray-address needs --executor ray")
    store = SweepStore(Path(args.dir))
    workers = args.workers or min(os.cpu_count() or 1, limits.MAX_WORKERS)
    if args.dry_run:
        return _print_plan(sweep, store, workers)
    if args.executor == "ray":
        import_ray()
        resources = Resources(train_threads=1, eval_workers=args.eval_workers or 1)
    else:
        resources = cell_resources(workers, args.eval_workers)
    executor = make_executor(args.executor, workers, args.ray_address, args.retries)
    where = f" at {args.ray_address}" if args.ray_address else f", {workers} worker(s)"
    _say(
        f"sweep {sweep.name}: {len(sweep.cells)} cells, {len(sweep.bases)} shared round-0 base(s), "
        f"into {store.path}; {args.executor}{where}, per cell {resources.train_threads} training "
        f"thread and {resources.eval_workers} evaluation worker(s)"
    )
    outcome = run_sweep(sweep, store, executor, resources, _say)
    _say(
        f"{sweep.name}: {len(outcome.ran)} cells run, {len(outcome.skipped)} skipped (finished "
        f"earlier), {len(outcome.copied)} copied (same configuration), {len(outcome.failed)} "
        f"failed, in {outcome.seconds:.0f} s"
    )
    if outcome.failed:
        for job, error in outcome.failed.items():
            err_console.print(f"failed: {job}: {error}", markup=False, highlight=False)
        err_console.print("run the same command again to retry them; finished cells are kept")
        return 1
    _say(f"report: aia bench report {store.path}")
    return 0


def _print_plan(sweep, store, workers: int) -> int:
    plan = plan_sweep(sweep, store)
    state = {c.id: "finished" for c in plan.finished}
    state.update({c.id: f"copy of {r['id']}" for c, r in plan.copies})
    for leader, followers in plan.followers.items():
        state[leader] = "to run"
        state.update({f.id: f"copy of {leader} when it ends" for f in followers})
    table = Table(title=f"{sweep.name}: {len(sweep.cells)} cells", title_justify="left")
    for col in ("cell", "settings", "shared round 0", "state"):
        table.add_column(col)
    for c in sweep.cells:
        settings = ", ".join(f"{k} {v}" for k, v in c.settings)
        table.add_row(c.id, settings, c.base.id, state[c.id])
    console.print(table)
    _say(_estimate_line(plan.jobs, estimate(plan.jobs, store, workers), workers))
    return 0


def _estimate_line(jobs, guess, workers: int) -> str:
    if not jobs:
        return "nothing to run: every cell has finished"
    bases = sum(j.kind == "base" for j in jobs)
    line = f"to run: {bases} shared base(s) and {len(jobs) - bases} cell(s)"
    if guess.timed:
        minutes = round(guess.seconds / 60)
        line += (
            f"; about {minutes // 60} h {minutes % 60:02d} min with {workers} worker(s) for the "
            f"{guess.timed} job(s) like ones finished in this directory (their median times)"
        )
    if guess.untimed:
        line += f"; {guess.untimed} job(s) have no finished job like them to go by"
    return line


def cmd_bench_scaling(args: argparse.Namespace) -> int:
    try:
        sweep = _load_sweep(args)
    except SweepConfigError as exc:
        return _usage_error(str(exc))
    if any(name == "ray" for name, _ in args.runs):
        import_ray()
    result = measure_scaling(sweep, Path(args.dir), args.runs, _say)
    for run in result["runs"]:
        incomplete = "" if run["complete"] else " (INCOMPLETE)"
        _say(
            f"{run['executor']} with {run['workers']} worker(s): {run['seconds']:.1f} s, "
            f"speed-up {run['speedup']:.2f}x{incomplete}"
        )
    differing = result["cells_differing"]
    _say("results identical across runs" if not differing
         else f"results differ in {len(differing)} cell(s): {', '.join(differing)}")
    _write_json(args.json, result)
    return 0
