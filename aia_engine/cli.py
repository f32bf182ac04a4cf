"""`aia`: the studio's command line.

Without a subcommand it opens the teaching app in a terminal (and, with no terminal, records
one oracle episode per task and says how it went).
Exit status: 0 done, 1 a problem with files or data, 2 bad usage (unknown names, bad numbers).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rich.console import Console

from aia_engine.errors import AiaError

# Piped output (files, logs, tests) gets room for the tables instead of Rich's 80 columns.
console = Console(width=None if sys.stdout.isatty() else 132)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 132)


class CliError(AiaError):
    """A problem the user can fix; the message says what and how. Exit status 1."""


# -- argument types ------------------------------------------------------------------------


def positive_int(text: str) -> int:
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return value


def seed_int(text: str) -> int:
    value = _int(text)
    if not 0 <= value < 2**31:
        raise argparse.ArgumentTypeError(f"a seed must be between 0 and 2147483647, got {text!r}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 0 and below 1, got {text!r}")
    return value


def method_name(text: str) -> str:
    from aia_engine.teach.methods import methods

    if text not in methods():
        raise argparse.ArgumentTypeError(f"unknown method {text!r}; valid methods: {', '.join(methods())}")
    return text


def teacher_name(text: str) -> str:
    from aia_engine.teach.simulated import PROFILES

    if text not in PROFILES:
        raise argparse.ArgumentTypeError(f"unknown teacher profile {text!r}; valid profiles: {', '.join(PROFILES)}")
    return text


def task_name(text: str) -> str:
    from aia_engine.tasks.registry import task_names

    if text not in task_names():
        raise argparse.ArgumentTypeError(
            f"unknown task {text!r}; valid tasks: {', '.join(task_names())}"
        )
    return text


# -- commands ------------------------------------------------------------------------------


def cmd_tasks(args: argparse.Namespace) -> int:
    from rich.table import Table

    from aia_engine.tasks.registry import task_class, task_names

    table = Table(title="Tasks", title_justify="left")
    table.add_column("task", style="bold", no_wrap=True)
    table.add_column("what success means", ratio=1)
    table.add_column("stages (cumulative)", no_wrap=True)
    table.add_column("max steps", justify="right")
    for name in task_names():
        cls = task_class(name)
        stages = "\n".join(f"{i}. {s}" for i, s in enumerate(cls.stage_names, 1))
        table.add_row(name, cls.description, stages, str(cls.max_steps))
    console.print(table)
    return 0


def cmd_demos(args: argparse.Namespace) -> int:
    from rich.progress import Progress

    from aia_engine.data.episode import episode_files, episode_path, save_episode
    from aia_engine.tasks.env import TaskEnv
    from aia_engine.teach.demos import record_oracle_episode

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(f"{out} exists and is not a directory; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    existing = episode_files(out)
    if existing and not args.append:
        raise CliError(
            f"{out} already holds {len(existing)} episode(s); nothing was written. "
            "Use --append to add to them, or choose an empty --out directory."
        )
    start = int(existing[-1].stem.split("_")[1]) + 1 if existing else 0
    env = TaskEnv(args.task, scene_camera=not args.no_scene)
    saved = failed = 0
    seed = args.seed
    try:
        with Progress(console=err_console, transient=False) as progress:
            bar = progress.add_task(f"{args.task} demonstrations", total=args.n)
            while saved < args.n:
                if failed > args.n:
                    raise CliError(
                        f"the oracle failed on {failed} seeds while recording {args.task}; "
                        "this is a bug in the task, please report it"
                    )
                episode = record_oracle_episode(env, seed)
                seed += 1
                if not episode.success:
                    failed += 1
                    continue
                save_episode(episode, episode_path(out, start + saved))
                saved += 1
                progress.update(bar, advance=1, description=f"{args.task} demonstrations (seed {seed - 1})")
    finally:
        env.close()
    note = f", skipped {failed} seed(s) the oracle failed" if failed else ""
    console.print(f"wrote {saved} demonstrations to {out} (seeds {args.seed}..{seed - 1}{note})")
    return 0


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


def _paper_results() -> dict | None:
    """The paper's figures from ../shared/reference, when this checkout sits beside it."""
    path = Path(__file__).resolve().parents[2] / "shared" / "reference" / "paper_results.json"
    return json.loads(path.read_text()) if path.exists() else None


def cmd_show(args: argparse.Namespace) -> int:
    """Watch the oracle perform tasks, wrist and scene views side by side."""
    import time

    from rich.live import Live
    from rich.table import Table

    from aia_engine.halfblock import halfblock_text
    from aia_engine.tasks.env import TaskEnv
    from aia_engine.tasks.registry import task_class
    from aia_engine.teach.demos import record_oracle_episode

    tasks = args.task or _all_tasks()
    if not console.is_terminal:
        # No terminal to animate: record one episode per task and summarise it.
        for task in tasks:
            env = TaskEnv(task)
            ep = record_oracle_episode(env, args.seed)
            env.close()
            console.print(f"{task}: {'success' if ep.success else 'failure'} in {ep.length} steps")
        return 0
    with Live(console=console, auto_refresh=False) as live:
        for task in tasks:
            names = task_class(task).stage_names
            env = TaskEnv(task, scene_camera=True)
            obs = env.reset(args.seed)
            for step in range(env.max_steps + 1):
                grid = Table.grid(padding=(0, 2))
                grid.add_row(halfblock_text(obs.rgb, 48), halfblock_text(obs.scene, 64))
                stages = "  ".join(
                    f"[green]✔ {n}[/]" if ok else f"[dim]· {n}[/]" for n, ok in zip(names, env.stages)
                )
                grid.add_row(f"[bold]{task}[/] seed {args.seed}  step {step}", stages)
                live.update(grid, refresh=True)
                if step == env.max_steps:
                    break
                t0 = time.perf_counter()
                result = env.step(env.oracle_action())
                obs = result.observation
                time.sleep(max(0.0, 0.05 - (time.perf_counter() - t0)))
                if result.done:
                    break
            env.close()
            time.sleep(0.8)
    return 0


def cmd_frames(args: argparse.Namespace) -> int:
    """Write the wrist and scene views at reset as PNGs: see what the policy and operator see."""
    import cv2

    from aia_engine.tasks.env import TaskEnv

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for task in args.task or _all_tasks():
        env = TaskEnv(task, scene_camera=True)
        obs = env.reset(args.seed)
        env.close()
        for view, rgb in (("wrist", obs.rgb), ("scene", obs.scene)):
            path = out / f"{task}_{view}.png"
            if not cv2.imwrite(str(path), rgb[:, :, ::-1]):
                raise CliError(f"could not write {path}")
            console.print(f"wrote {path}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from aia_engine.policy.checkpoint import clone_policy, load_checkpoint, save_checkpoint
    from aia_engine.policy.fit import fit_policy, load_episode_dirs
    from aia_engine.policy.config import TrainConfig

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
        f"wrote {args.out}: {len(episodes)} episodes, {result.epochs} epochs in {result.seconds:.1f} s "
        f"({result.frames_per_second:.0f} frames/s), training loss {result.train_loss[-1]:.4f}{val}"
    )
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from rich.progress import Progress
    from rich.table import Table

    from aia_engine.policy.checkpoint import load_checkpoint
    from aia_engine.policy.evaluate import evaluate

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
        bar = progress.add_task(f"evaluating on {task}", total=args.episodes)
        report = evaluate(
            task, Path(args.checkpoint) if args.checkpoint else None, args.episodes,
            seed=args.seed, workers=args.workers, exclude_seeds=exclude,
            progress=lambda _: progress.advance(bar),
        )
    lo, hi = report.interval
    table = Table(title=f"{task}: {args.checkpoint or 'oracle'}", title_justify="left")
    table.add_column("stage")
    table.add_column("cumulative success", justify="right")
    for i, (name, rate) in enumerate(zip(report.stage_names, report.stage_rates), 1):
        table.add_row(f"{i}. {name}", f"{rate:.0%}")
    console.print(table)
    console.print(
        f"success {report.success_rate:.0%} (95% interval {lo:.0%}-{hi:.0%}) over {report.episodes} "
        f"episodes, mean length {report.mean_length:.1f} steps, {report.seconds:.1f} s with "
        f"{args.workers} worker(s)"
    )
    _write_json(args.json, report.as_dict())
    return 0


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
            str(m.delay_truncation), f"{short_variant(m.standardise)} {m.length}" if m.standardise else "-",
        )
    console.print(table)
    for m in methods().values():
        console.print(f"[bold]{m.name}[/]: {m.description}", highlight=False)
    return 0


def cmd_sessions(args: argparse.Namespace) -> int:
    from rich.markup import escape
    from rich.table import Table

    from aia_engine.data.locations import sessions_dir
    from aia_engine.data.session import Session, SessionError

    root = sessions_dir(args.sessions_dir)
    table = Table(title=f"Sessions in {escape(str(root))}", title_justify="left")
    for col in ("session", "task", "method", "teacher", "rounds", "best success", "state"):
        table.add_column(col)
    for path in sorted(p for p in root.glob("*") if p.is_dir()) if root.is_dir() else []:
        try:
            session = Session.open(path)
            state = session.state()
        except (SessionError, AiaError) as exc:
            table.add_row(escape(path.name), "", "", "", "", "", f"[red]unreadable: {escape(str(exc))}[/]")
            continue
        spec = session.spec
        best = max((e["success_rate"] for e in state.evaluated.values()), default=None)
        done = "finished" if state.finished else f"round {max(state.trained, default=-1) + 1} in progress"
        table.add_row(
            escape(path.name), spec.task, spec.method, escape(spec.teacher),
            f"{len([r for r in state.evaluated if r > 0])}/{spec.rounds}",
            f"{best:.0%}" if best is not None else "-", done,
        )
    console.print(table)
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from aia_engine.data.session import SessionSpec
    from aia_engine.teach.sessions import create_session

    spec = SessionSpec(
        task=args.task, method=args.method, teacher=args.teacher, rounds=args.rounds,
        episodes_per_round=args.episodes_per_round, initial_demos=args.demos, seed=args.seed,
        eval_episodes=args.eval_episodes, eval_workers=args.workers,
        pretrain_updates=args.pretrain_updates, finetune_epochs=args.finetune_epochs,
    )
    session = create_session(spec, args.session, args.sessions_dir)
    console.print(f"session {session.path}")
    return _drive(session)


def cmd_resume(args: argparse.Namespace) -> int:
    from aia_engine.data.session import Session

    session = Session.open(Path(args.session))
    console.print(f"resuming {args.session}")
    return _drive(session)


def cmd_teach(args: argparse.Namespace) -> int:
    from aia_tui.app import run_teach

    options = {k: getattr(args, k) for k in (
        "rounds", "episodes_per_round", "demos", "eval_episodes", "workers", "pretrain_updates", "finetune_epochs", "seed")}
    return run_teach(task=args.task, method=args.method, teacher=args.teacher, graphics=args.graphics,
                     theme=args.theme, sessions_dir=args.sessions_dir, **options)


def cmd_review(args: argparse.Namespace) -> int:
    from aia_tui.app import run_review

    return run_review(args.session, graphics=args.graphics, theme=args.theme, sessions_dir=args.sessions_dir)


def cmd_export(args: argparse.Namespace) -> int:
    from aia_engine.data.export import export_command

    console.print(export_command(args.session, args.format, args.out), markup=False, highlight=False)
    return 0


def _drive(session) -> int:
    """Run a session headless with the simulated teacher named in it, printing each round."""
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

        run_session(session, teacher, LoopProgress(
            message=lambda text: bars.console.print(text, highlight=False),
            episode_done=on_episode, train_epoch=on_epoch, eval_episode=on_eval, round_done=on_round,
        ))
    console.print(f"session {session.path} finished")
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


# -- wiring --------------------------------------------------------------------------------


def _all_tasks() -> list[str]:
    from aia_engine.tasks.registry import task_names

    return task_names()


def _write_json(path: str | None, data: dict) -> None:
    if path:
        from aia_engine.data.atomic import write_bytes_atomic

        write_bytes_atomic(Path(path), (json.dumps(data, indent=2) + "\n").encode())
        console.print(f"wrote {path}")


def build_parser() -> argparse.ArgumentParser:
    from aia_engine.policy.config import TrainConfig

    train_defaults = TrainConfig()
    parser = argparse.ArgumentParser(prog="aia", description="AIA Teaching Studio")
    from aia_engine import __version__

    parser.add_argument("--version", action="version", version=f"aia {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    teach = sub.add_parser("teach", help="the teaching app (the default in a terminal)")
    teach.add_argument("--task", type=task_name, help="start directly with this task (and --method)")
    teach.add_argument("--method", type=method_name)
    teach.add_argument("--teacher", help="keyboard (you, the default) or a simulated profile")
    for flag in ("--rounds", "--episodes-per-round", "--demos", "--eval-episodes", "--workers",
                 "--pretrain-updates", "--finetune-epochs"):
        teach.add_argument(flag, type=positive_int)
    teach.add_argument("--seed", type=seed_int)
    teach.add_argument("--graphics", default="auto", help="auto | halfblock | sixel | kitty")
    teach.add_argument("--theme", help="a theme from themes/ (default: the one you chose last)")
    teach.add_argument("--sessions-dir", help="where sessions live")
    teach.set_defaults(func=cmd_teach)

    review = sub.add_parser("review", help="review sessions: rounds, episodes, frame playback")
    review.add_argument("session", nargs="?", help="a session directory (default: the list)")
    review.add_argument("--graphics", default="auto", help="auto | halfblock | sixel | kitty")
    review.add_argument("--theme", help="a theme from themes/")
    review.add_argument("--sessions-dir", help="where sessions live")
    review.set_defaults(func=cmd_review)

    show = sub.add_parser("show", help="watch the oracle perform the tasks (the default without a terminal)")
    show.add_argument("--task", type=task_name, action="append", help="task to show (repeatable; default all)")
    show.add_argument("--seed", type=seed_int, default=0)
    show.set_defaults(func=cmd_show)

    tasks = sub.add_parser("tasks", help="list the tasks and their stages")
    tasks.set_defaults(func=cmd_tasks)

    demos = sub.add_parser("demos", help="record oracle demonstrations as episode files")
    demos.add_argument("--task", type=task_name, required=True)
    demos.add_argument("--n", type=positive_int, required=True, help="number of demonstrations")
    demos.add_argument("--seed", type=seed_int, default=0, help="seed of the first episode (then +1 each)")
    demos.add_argument("--out", required=True, help="directory for episode_NNNNN.npz files")
    demos.add_argument("--append", action="store_true", help="add to episodes already in --out")
    demos.add_argument("--no-scene", action="store_true", help="do not record scene-camera frames")
    demos.set_defaults(func=cmd_demos)

    frames = sub.add_parser("frames", help="save the wrist and scene views at reset as PNG files")
    frames.add_argument("--task", type=task_name, action="append", help="task (repeatable; default all)")
    frames.add_argument("--seed", type=seed_int, default=0)
    frames.add_argument("--out", default="docs/images", help="directory for the PNG files")
    frames.set_defaults(func=cmd_frames)

    train = sub.add_parser("train", help="train a policy by behavioural cloning from episode directories")
    train.add_argument("episodes", nargs="+", help="directories of episode files")
    train.add_argument("--out", required=True, help="checkpoint file to write (.safetensors)")
    train.add_argument("--init", help="fine-tune this checkpoint instead of starting from scratch")
    train.add_argument("--epochs", type=positive_int, default=train_defaults.epochs)
    train.add_argument("--batch-size", type=positive_int, default=train_defaults.batch_size)
    train.add_argument("--lr", type=positive_float, default=train_defaults.lr)
    train.add_argument("--val-fraction", type=fraction, default=0.1, help="episodes held out for validation")
    train.add_argument("--seed", type=seed_int, default=0)
    train.set_defaults(func=cmd_train)

    ev = sub.add_parser("eval", help="evaluate a checkpoint on held-out seeds")
    ev.add_argument("checkpoint", nargs="?", help="checkpoint file (.safetensors)")
    ev.add_argument("--oracle", action="store_true", help="evaluate the task's oracle instead")
    ev.add_argument("--task", type=task_name, help="task (default: the checkpoint's)")
    ev.add_argument("--episodes", type=positive_int, default=50)
    ev.add_argument("--seed", type=seed_int, default=0, help="evaluation seed set")
    ev.add_argument("--workers", type=positive_int, default=1, help="parallel worker processes")
    ev.add_argument("--json", help="also write the report to this JSON file")
    ev.set_defaults(func=cmd_eval)

    meth = sub.add_parser("methods", help="list the methods and what each sets")
    meth.set_defaults(func=cmd_methods)

    run = sub.add_parser("run", help="run a teaching session headless with a simulated teacher")
    run.add_argument("--task", type=task_name, required=True)
    run.add_argument("--method", type=method_name, required=True)
    run.add_argument("--rounds", type=positive_int, default=3)
    run.add_argument("--episodes-per-round", type=positive_int, default=10)
    run.add_argument("--teacher", type=teacher_name, default="typical", help="simulated teacher profile")
    run.add_argument("--seed", type=seed_int, default=0)
    run.add_argument("--demos", type=positive_int, default=20, help="initial demonstrations")
    run.add_argument("--eval-episodes", type=positive_int, default=50)
    run.add_argument("--workers", type=positive_int, default=2, help="evaluation worker processes")
    run.add_argument("--pretrain-updates", type=positive_int, default=500)
    run.add_argument("--finetune-epochs", type=positive_int, default=15)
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
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        default = "teach" if sys.stdin.isatty() and sys.stdout.isatty() else "show"
        args = parser.parse_args([default, *(argv or [])])
    try:
        return args.func(args)
    except AiaError as exc:
        from rich.markup import escape

        err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        return 1
    except KeyboardInterrupt:
        err_console.print("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
