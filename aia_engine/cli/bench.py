"""The benchmarks: `aia bench step`, `policy`, `eval`, `bc`, `compare`, `latency`, `retrain`, `oracle`."""

from __future__ import annotations

import argparse
from pathlib import Path

from aia_engine.cli.common import (
    _all_tasks, _paper_results, _write_json, console, err_console, method_name, positive_float,
    positive_int, seed_int, task_name,
)


def cmd_bench_step(args: argparse.Namespace) -> int:
    from rich.table import Table

    from aia_engine.bench.step import PARTS, measure_step_cost

    tasks = args.task or _all_tasks()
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
    from rich.progress import Progress
    from rich.table import Table

    from aia_engine.bench.oracle import PERTURB_RANGE, check_oracle

    tasks = args.task or _all_tasks()
    reports = []
    with Progress(console=err_console) as progress:
        for task in tasks:
            bar = progress.add_task(task, total=args.episodes)
            reports.append(
                check_oracle(task, args.episodes, args.seed, lambda: progress.advance(bar))
            )
    table = Table(
        title=f"Oracle over {args.episodes} seeds from {args.seed} "
        f"(perturbed: {PERTURB_RANGE[0]}-{PERTURB_RANGE[1]} random actions first)",
        title_justify="left",
    )
    for col in ("task", "success", "perturbed success", "median length", "max length", "limit"):
        table.add_column(col, justify="left" if col == "task" else "right", no_wrap=col == "task")
    for r in reports:
        table.add_row(
            r.task, f"{r.success_rate:.0%}", f"{r.perturbed_success_rate:.0%}",
            f"{r.median_length:.0f}", str(r.max_length), str(r.max_steps),
        )
    console.print(table)
    _write_json(args.json, {"episodes": args.episodes, "seed": args.seed, "results": [r.as_dict() for r in reports]})
    return 0


def cmd_bench_policy(args: argparse.Namespace) -> int:
    from aia_engine.bench.policy import measure_inference, measure_throughput

    result = measure_throughput(batch_size=16, steps=150, repeats=args.repeats)
    console.print(
        f"training, batch 16x150, median of {args.repeats}: naive reference loop "
        f"{result.naive_frames_per_s:.0f} frames/s, project {result.project_frames_per_s:.0f} "
        f"frames/s, ratio {result.ratio:.2f}x"
    )
    inference = measure_inference()
    console.print(
        f"inference per control step (1 thread): median {inference['median_ms']:.2f} ms, "
        f"p90 {inference['p90_ms']:.2f} ms over {inference['steps']} steps"
    )
    _write_json(args.json, {"training": result.as_dict(), "inference": inference})
    return 0


def cmd_bench_eval(args: argparse.Namespace) -> int:
    import tempfile

    from aia_engine.bench.evaluation import measure_eval_scaling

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
    from aia_engine.bench.retrain import measure_retrain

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


def cmd_bench_latency(args: argparse.Namespace) -> int:
    from aia_tui.latency import measure_key_latency

    r = measure_key_latency(presses=args.presses, task=args.task, speed=args.speed, progress=err_console.print)
    console.print(
        f"key press -> engine applying the motion, {r.get('presses', args.presses)} presses: median "
        f"{r['median_ms']:.1f} ms, p90 {r['p90_ms']:.1f} ms, max {r['max_ms']:.1f} ms (goal <= {r['goal_ms']} ms)"
    )
    _write_json(args.json, r)
    return 0


def cmd_bench_compare(args: argparse.Namespace) -> int:
    from aia_engine.bench.compare import compare_sessions, write_comparison

    result = compare_sessions([Path(p) for p in args.sessions], _paper_results())
    write_comparison(result, Path(args.out), args.note or "")
    console.print(f"wrote {args.out} and {Path(args.out).with_suffix('.json')}")
    return 0


def _untrained_checkpoint(directory: Path, task: str) -> Path:
    import numpy as np

    from aia_engine.policy.checkpoint import Checkpoint, save_checkpoint
    from aia_engine.policy.network import ConvLSTMPolicy
    from aia_engine.policy.normalise import Normaliser

    identity = Normaliser(np.zeros(8, np.float32), np.full(8, 0.02, np.float32))
    path = directory / "untrained.safetensors"
    save_checkpoint(Checkpoint(ConvLSTMPolicy(), identity, identity, {"task": task}), path)
    return path


def cmd_bench_bc(args: argparse.Namespace) -> int:
    import platformdirs

    from aia_engine.bench.bc import DEMO_COUNTS, BCProtocol, run_cell, write_report

    protocol = BCProtocol(updates=args.updates, eval_episodes=args.episodes, workers=args.workers, seed=args.seed)
    out = Path(args.out)
    work = Path(args.work) if args.work else Path(platformdirs.user_cache_dir("aia-studio")) / "bench-bc"
    cells = []
    for task in args.task or _all_tasks():
        for n in args.demos or DEMO_COUNTS:
            cells.append(run_cell(task, n, out / "bc", work, protocol, lambda m: console.print(m)))
            write_report(cells, _paper_results(), out / "bc_baselines.md", protocol)
    console.print(f"wrote {out / 'bc_baselines.md'}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add `bench` and its subcommands."""
    bench = sub.add_parser("bench", help="benchmarks")
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="BENCH", required=True)
    step = bench_sub.add_parser("step", help="median cost per control step, by part")
    step.add_argument("--task", type=task_name, action="append", help="task (repeatable; default all)")
    step.add_argument("--steps", type=positive_int, default=200, help="control steps per task")
    step.add_argument("--seed", type=seed_int, default=0)
    step.add_argument("--json", help="also write the figures to this JSON file")
    step.set_defaults(func=cmd_bench_step)
    pol = bench_sub.add_parser("policy", help="training throughput against a naive loop; inference time")
    pol.add_argument("--repeats", type=positive_int, default=5)
    pol.add_argument("--json", help="also write the figures to this JSON file")
    pol.set_defaults(func=cmd_bench_policy)
    bev = bench_sub.add_parser("eval", help="evaluation episodes/s with 1 and 2 workers")
    bev.add_argument("--task", type=task_name, default="push_button")
    bev.add_argument("--checkpoint", help="checkpoint to run (default: an untrained policy)")
    bev.add_argument("--episodes", type=positive_int, default=8)
    bev.add_argument("--json", help="also write the figures to this JSON file")
    bev.set_defaults(func=cmd_bench_eval)
    bc = bench_sub.add_parser("bc", help="BC baselines with 10/20/100 demonstrations (resumable)")
    bc.add_argument("--task", type=task_name, action="append", help="task (repeatable; default all)")
    bc.add_argument("--demos", type=positive_int, action="append", help="demonstration counts (default 10, 20, 100)")
    bc.add_argument("--updates", type=positive_int, default=500, help="gradient updates per cell")
    bc.add_argument("--episodes", type=positive_int, default=50, help="evaluation episodes per cell")
    bc.add_argument("--workers", type=positive_int, default=2)
    bc.add_argument("--seed", type=seed_int, default=0)
    bc.add_argument("--out", default="docs/results", help="where bc_baselines.md and bc/ cells go")
    bc.add_argument("--work", help="demonstrations and checkpoints (default: the user cache)")
    bc.set_defaults(func=cmd_bench_bc)
    cmp_ = bench_sub.add_parser("compare", help="success per round across sessions (BC-N, CEIL, AIA, ...)")
    cmp_.add_argument("sessions", nargs="+", help="session directories")
    cmp_.add_argument("--out", default="docs/results/first_comparison.md", help="Markdown file (JSON beside it)")
    cmp_.add_argument("--note", help="a paragraph on the protocol, put above the table")
    cmp_.set_defaults(func=cmd_bench_compare)
    lat = bench_sub.add_parser("latency", help="key press to the engine applying the motion")
    lat.add_argument("--presses", type=positive_int, default=60)
    lat.add_argument("--task", type=task_name, default="push_button")
    lat.add_argument("--speed", type=positive_float, default=1.0)
    lat.add_argument("--json", help="also write the figures to this JSON file")
    lat.set_defaults(func=cmd_bench_latency)
    rt = bench_sub.add_parser("retrain", help="fine-tuning time and loss between rounds")
    rt.add_argument("--task", type=task_name, default="pick_and_lift")
    rt.add_argument("--epochs", type=positive_int, default=15, help="epochs of the short schedule")
    rt.add_argument("--long-factor", type=positive_int, default=5, help="the long schedule's multiple")
    rt.add_argument("--method", type=method_name, help="process the episodes as this method does (e.g. aia)")
    rt.add_argument("--json", help="also write the figures to this JSON file")
    rt.set_defaults(func=cmd_bench_retrain)
    oracle = bench_sub.add_parser("oracle", help="oracle success, plain and from perturbed states")
    oracle.add_argument("--task", type=task_name, action="append", help="task (repeatable; default all)")
    oracle.add_argument("--episodes", type=positive_int, default=50)
    oracle.add_argument("--seed", type=seed_int, default=0)
    oracle.add_argument("--json", help="also write the figures to this JSON file")
    oracle.set_defaults(func=cmd_bench_oracle)
