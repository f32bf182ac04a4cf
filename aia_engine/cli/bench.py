"""The benchmarks: `aia bench step`, `policy`, `eval`, `compare`, `retrain`, `oracle`, and the
sweeps that reproduce the paper: `sweep`, `report`, `archive`, `presets`,
`scaling`."""

from __future__ import annotations

import argparse
from pathlib import Path

from aia_engine import limits
from aia_engine.cli.common import (
    CliError, _all_tasks, _paper_results, _write_json, console, count, err_console, literal, method_name,
    output_file, seed_int, task_name, teacher_name,
)
from aia_engine.data.session import SessionSpec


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
        title=f"Oracle over {args.episodes} held-out scenes (benchmark seed {args.seed}; "
        f"perturbed: {PERTURB_RANGE[0]}-{PERTURB_RANGE[1]} random actions first)",
        title_justify="left",
    )
    for col in ("task", "success", "perturbed success", "median length", "min", "max", "limit", "s/demo"):
        table.add_column(col, justify="left" if col == "task" else "right", no_wrap=col == "task")
    for r in reports:
        table.add_row(
            r.task, f"{r.success_rate:.0%}", f"{r.perturbed_success_rate:.0%}",
            f"{r.median_length:.0f}", str(r.min_length), str(r.max_length), str(r.max_steps),
            f"{r.demo_seconds:.1f}",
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


def cmd_bench_pretrain(args: argparse.Namespace) -> int:
    from aia_engine.bench.retrain import measure_pretrain

    r = measure_pretrain(args.task, updates=args.updates, long_factor=args.long_factor, method=args.method,
                         seed=args.seed)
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


# -- sweeps --------------------------------------------------------------------------------

SWEEP_SETTINGS = (
    "demos", "rounds", "episodes_per_round", "eval_episodes", "teacher", "pretrain_updates",
    "finetune_epochs",
)
DEFAULT_SWEEP_DIR = "sweeps"


def _say(text: str) -> None:
    console.print(text, markup=False, highlight=False)


def _usage_error(text: str) -> int:
    from rich.markup import escape

    err_console.print(f"[bold red]error:[/] {escape(text)}", highlight=False, soft_wrap=True)
    return 2


def _load_sweep(args: argparse.Namespace):
    """The sweep named on the command line, with the command line's overrides."""
    from aia_engine.bench.sweep.config import Overrides, load_sweep

    settings = {k: getattr(args, k) for k in SWEEP_SETTINGS if getattr(args, k) is not None}
    return load_sweep(
        args.sweep,
        Overrides(tasks=args.tasks, methods=args.methods, seeds=args.seeds, settings=settings),
    )


def cmd_bench_sweep(args: argparse.Namespace) -> int:
    import os

    from aia_engine.bench.sweep.config import SweepConfigError
    from aia_engine.bench.sweep.executors import import_ray, make_executor
    from aia_engine.bench.sweep.run import cell_resources, run_sweep
    from aia_engine.bench.sweep.store import SweepStore
    from aia_engine.teach.loop import Resources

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
    from rich.table import Table

    from aia_engine.bench.sweep.estimate import estimate
    from aia_engine.bench.sweep.plan import plan_sweep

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


def cmd_bench_presets(args: argparse.Namespace) -> int:
    from rich.table import Table

    from aia_engine.bench.sweep.config import load_sweep, preset_names

    table = Table(title="Sweep presets (`aia bench sweep PRESET`)", title_justify="left")
    counts = ("cells", "shared bases", "tasks", "seeds")
    for col in ("preset", *counts, "methods", "what"):
        table.add_column(col, justify="right" if col in counts else "left")
    for name in preset_names():
        sweep = load_sweep(name)
        cells = sweep.cells
        table.add_row(
            name, str(len(cells)), str(len(sweep.bases)), str(len({c.task for c in cells})),
            str(len({c.seed for c in cells})), ", ".join(dict.fromkeys(c.method for c in cells)),
            sweep.description,
        )
    console.print(table)
    return 0


def _require_sweep_dirs(dirs: list[str]) -> None:
    missing = [d for d in dirs if not (Path(d) / "sweeps").is_dir()]
    if missing:
        raise CliError(
            f"{', '.join(missing)}: not a sweep directory (no sweeps/ in it); "
            "run `aia bench sweep` first"
        )


def cmd_bench_report(args: argparse.Namespace) -> int:
    from aia_engine.bench.sweep.report import collect_pages, write_report

    _require_sweep_dirs(args.sweep_dirs)
    pages = collect_pages([Path(d) for d in args.sweep_dirs], args.sweep)
    if not pages:
        raise CliError(f"no sweep named {', '.join(args.sweep)} in {', '.join(args.sweep_dirs)}")
    for path in write_report(pages, Path(args.out), _paper_results()):
        _say(f"wrote {path}")
    return 0


def cmd_bench_archive(args: argparse.Namespace) -> int:
    from aia_engine.bench.sweep.store import RESULT, SweepStore

    _require_sweep_dirs([args.sweep_dir])
    source, out = Path(args.sweep_dir), Path(args.out)
    if out.resolve() == source.resolve():
        raise CliError(f"{out}: the archive must be another directory than the sweep")
    copied = SweepStore(source).archive(out)
    results = sum(p.name == RESULT for p in copied)
    _say(f"archived {results} finished cell(s) of {source} into {out} (no sessions)")
    return 0


def cmd_bench_cost(args: argparse.Namespace) -> int:
    from aia_engine.bench.sweep.cost import PHASES, sweep_costs

    _require_sweep_dirs([args.sweep_dir])
    costs = sweep_costs(Path(args.sweep_dir))
    for kind, rows in (("base", costs["median_base"]), ("cell", costs["median_cell"])):
        for name, m in rows.items():
            parts = ", ".join(f"{phase} {m[phase]:.0f} s" for phase in PHASES if m[phase])
            console.print(f"median {kind} {literal(name)} (n={m['n']}): {m['total']:.0f} s ({parts})")
    console.print(f"total {costs['total_seconds'] / 3600:.2f} h of session time")
    _write_json(args.json, costs)
    return 0


def cmd_bench_scaling(args: argparse.Namespace) -> int:
    from aia_engine.bench.sweep.config import SweepConfigError
    from aia_engine.bench.sweep.executors import import_ray
    from aia_engine.bench.sweep.scaling import measure_scaling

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


def _names(kind: str):
    """An argparse type: a comma-separated list of valid ``kind`` names (tasks or methods)."""
    check = task_name if kind == "task" else method_name

    def parse(text: str) -> tuple[str, ...]:
        return tuple(check(part.strip()) for part in text.split(",") if part.strip())

    return parse


def _seeds(text: str) -> tuple[int, ...]:
    seeds = tuple(seed_int(part.strip()) for part in text.split(",") if part.strip())
    if len(seeds) > limits.MAX_SWEEP_SEEDS:
        raise argparse.ArgumentTypeError(f"at most {limits.MAX_SWEEP_SEEDS} seeds, got {len(seeds)}")
    return seeds


def _runs(text: str):
    from aia_engine.bench.sweep.config import parse_runs

    try:
        runs = parse_runs(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    for name, workers in runs:
        if workers > limits.MAX_WORKERS:
            raise argparse.ArgumentTypeError(f"{name}:{workers}: at most {limits.MAX_WORKERS} workers")
    return runs


def _add_selection(p: argparse.ArgumentParser) -> None:
    """What `sweep` and `scaling` take: the sweep, and overrides of its cells and settings."""
    p.add_argument("sweep", metavar="PRESET_OR_TOML",
                   help="a preset (`aia bench presets`) or a sweep TOML file")
    p.add_argument("--tasks", type=_names("task"), help="only these tasks (comma-separated)")
    p.add_argument("--methods", type=_names("method"),
                   help="only the cells of these methods (comma-separated)")
    p.add_argument("--seeds", type=_seeds,
                   help=f"these seeds instead (comma-separated, e.g. 0,1; at most {limits.MAX_SWEEP_SEEDS})")
    p.add_argument("--demos", type=count(limits.MAX_DEMOS),
                   help=f"initial demonstrations, for every cell (1-{limits.MAX_DEMOS})")
    p.add_argument("--rounds", type=count(limits.MAX_ROUNDS), help=f"1-{limits.MAX_ROUNDS}")
    p.add_argument("--episodes-per-round", type=count(limits.MAX_EPISODES_PER_ROUND),
                   help=f"1-{limits.MAX_EPISODES_PER_ROUND}")
    p.add_argument("--eval-episodes", type=count(limits.MAX_EVAL_EPISODES),
                   help=f"evaluation episodes per checkpoint (1-{limits.MAX_EVAL_EPISODES})")
    p.add_argument("--teacher", type=teacher_name, help="simulated teacher profile")
    p.add_argument("--pretrain-updates", type=count(limits.MAX_PRETRAIN_UPDATES),
                   help=f"1-{limits.MAX_PRETRAIN_UPDATES}")
    p.add_argument("--finetune-epochs", type=count(limits.MAX_FINETUNE_EPOCHS),
                   help=f"1-{limits.MAX_FINETUNE_EPOCHS}")


def _add_sweep_parsers(bench_sub: argparse._SubParsersAction) -> None:
    from aia_engine.bench.sweep.config import DEFAULT_SCALING_RUNS as DEFAULT_RUNS, EXECUTORS

    sw = bench_sub.add_parser(
        "sweep", help="run a sweep of teaching sessions (resumable: finished cells are kept)"
    )
    _add_selection(sw)
    sw.add_argument("--dir", default=DEFAULT_SWEEP_DIR,
                    help=f"sweep directory (default ./{DEFAULT_SWEEP_DIR}; presets run into one "
                    "directory share the cells they have in common)")
    sw.add_argument("--executor", choices=EXECUTORS, default="local",
                    help="local processes (default) or Ray")
    sw.add_argument("--workers", type=count(limits.MAX_WORKERS),
                    help=f"cells at once (1-{limits.MAX_WORKERS}; default: the cores)")
    sw.add_argument("--eval-workers", type=count(limits.MAX_WORKERS),
                    help=f"evaluation processes per cell (1-{limits.MAX_WORKERS}; default: cores/workers "
                    "locally; 1 on Ray)")
    sw.add_argument("--ray-address", help="join this Ray cluster (default: a local Ray instance)")
    sw.add_argument("--retries", type=count(limits.MAX_RETRIES, lowest=0), default=2,
                    help=f"Ray: times a job is retried when its worker dies (0-{limits.MAX_RETRIES})")
    sw.add_argument("--dry-run", action="store_true", help="list the cells and their state only")
    sw.set_defaults(func=cmd_bench_sweep)

    rep = bench_sub.add_parser("report", help="tables and figures of sweeps, beside the paper's")
    rep.add_argument("sweep_dirs", nargs="+", metavar="SWEEPDIR", help="sweep directories")
    rep.add_argument("--out", default="docs/results", help="where the Markdown, JSON and SVG go")
    rep.add_argument("--sweep", action="append",
                     help="only this sweep (repeatable; default: every sweep run into SWEEPDIR)")
    rep.set_defaults(func=cmd_bench_report)

    arc = bench_sub.add_parser(
        "archive", help="copy a sweep's results, without its sessions, to commit or resume from"
    )
    arc.add_argument("sweep_dir", metavar="SWEEPDIR", help="the sweep directory")
    arc.add_argument("--out", required=True,
                     help="where the manifests and each finished cell's result.json and log go")
    arc.set_defaults(func=cmd_bench_archive)

    cost = bench_sub.add_parser("cost", help="where a sweep's time went: each phase of every base and cell")
    cost.add_argument("sweep_dir", metavar="SWEEPDIR", help="the sweep directory (not an archive: it reads the sessions)")
    cost.add_argument("--json", type=output_file, help="also write every figure to this JSON file")
    cost.set_defaults(func=cmd_bench_cost)

    pre = bench_sub.add_parser("presets", help="the sweep presets and their cell counts")
    pre.set_defaults(func=cmd_bench_presets)

    sc = bench_sub.add_parser(
        "scaling", help="wall time of one sweep on 1 and 2 local workers and on Ray"
    )
    _add_selection(sc)
    sc.add_argument("--dir", required=True, help="a new directory; each run gets its own in it")
    default_runs = ",".join(f"{n}:{w}" for n, w in DEFAULT_RUNS)
    sc.add_argument("--runs", type=_runs, default=list(DEFAULT_RUNS),
                    help=f"EXECUTOR:WORKERS,... (WORKERS 1-{limits.MAX_WORKERS}; default {default_runs})")
    sc.add_argument("--json", help="also write the figures to this JSON file")
    sc.set_defaults(func=cmd_bench_scaling)


def add_parsers(sub: argparse._SubParsersAction) -> argparse._SubParsersAction:
    """Add `bench` and its subcommands; returns them, for the app's benchmark (`bench latency`)."""
    bench = sub.add_parser("bench", help="benchmarks")
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="BENCH", required=True)
    step = bench_sub.add_parser("step", help="median cost per control step, by part")
    step.add_argument("--task", type=task_name, action="append", help="task (repeatable; default all)")
    step.add_argument("--steps", type=count(limits.MAX_BENCH_STEPS), default=200,
                      help=f"control steps per task (1-{limits.MAX_BENCH_STEPS})")
    step.add_argument("--seed", type=seed_int, default=0)
    step.add_argument("--json", help="also write the figures to this JSON file")
    step.set_defaults(func=cmd_bench_step)
    pol = bench_sub.add_parser("policy", help="training throughput against a naive loop; inference time")
    pol.add_argument("--repeats", type=count(limits.MAX_BENCH_REPEATS), default=5,
                     help=f"1-{limits.MAX_BENCH_REPEATS}")
    pol.add_argument("--json", help="also write the figures to this JSON file")
    pol.set_defaults(func=cmd_bench_policy)
    bev = bench_sub.add_parser("eval", help="evaluation episodes/s with 1 and 2 workers")
    bev.add_argument("--task", type=task_name, default="push_button")
    bev.add_argument("--checkpoint", help="checkpoint to run (default: an untrained policy)")
    bev.add_argument("--episodes", type=count(limits.MAX_EVAL_EPISODES), default=8,
                     help=f"1-{limits.MAX_EVAL_EPISODES}")
    bev.add_argument("--json", help="also write the figures to this JSON file")
    bev.set_defaults(func=cmd_bench_eval)
    cmp_ = bench_sub.add_parser("compare", help="success per round across sessions (BC-N, CEIL, AIA, ...)")
    cmp_.add_argument("sessions", nargs="+", help="session directories")
    cmp_.add_argument("--out", default="docs/results/first_comparison.md", help="Markdown file (JSON beside it)")
    cmp_.add_argument("--note", help="a paragraph on the protocol, put above the table")
    cmp_.set_defaults(func=cmd_bench_compare)
    rt = bench_sub.add_parser("retrain", help="fine-tuning time and loss between rounds")
    rt.add_argument("--task", type=task_name, default="pick_and_lift")
    rt.add_argument("--epochs", type=count(limits.MAX_EPOCHS), default=15,
                    help=f"epochs of the short schedule (1-{limits.MAX_EPOCHS})")
    rt.add_argument("--long-factor", type=count(limits.MAX_RETRAIN_FACTOR), default=5,
                    help=f"the long schedule's multiple (1-{limits.MAX_RETRAIN_FACTOR})")
    rt.add_argument("--method", type=method_name, help="process the episodes as this method does (e.g. aia)")
    rt.add_argument("--json", help="also write the figures to this JSON file")
    rt.set_defaults(func=cmd_bench_retrain)
    pt = bench_sub.add_parser("pretrain", help="pre-training loss: the session's updates against a longer schedule")
    pt.add_argument("--task", type=task_name, default="pick_and_lift")
    pt.add_argument("--updates", type=count(limits.MAX_PRETRAIN_UPDATES), default=SessionSpec.pretrain_updates,
                    help="updates of the short schedule (default: a session's, %(default)s)")
    pt.add_argument("--long-factor", type=count(limits.MAX_RETRAIN_FACTOR), default=2,
                    help=f"the long schedule's multiple (1-{limits.MAX_RETRAIN_FACTOR})")
    pt.add_argument("--method", type=method_name, default="ceil", help="process the demonstrations as this method does")
    pt.add_argument("--seed", type=count(2**31 - 1, lowest=0), default=0, help="the training seed")
    pt.add_argument("--json", type=output_file, help="also write the figures to this JSON file")
    pt.set_defaults(func=cmd_bench_pretrain)
    oracle = bench_sub.add_parser("oracle", help="oracle success, plain and from perturbed states")
    oracle.add_argument("--task", type=task_name, action="append", help="task (repeatable; default all)")
    oracle.add_argument("--episodes", type=count(limits.MAX_EVAL_EPISODES), default=50,
                        help=f"1-{limits.MAX_EVAL_EPISODES}")
    oracle.add_argument("--seed", type=seed_int, default=0,
                        help="benchmark seed: picks held-out scenes no test or session uses")
    oracle.add_argument("--json", help="also write the figures to this JSON file")
    oracle.set_defaults(func=cmd_bench_oracle)
    _add_sweep_parsers(bench_sub)
    return bench_sub
