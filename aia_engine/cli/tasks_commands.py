"""The task commands: `aia tasks`, `demos`, `frames` and `show` (their parsers:
aia_engine.cli.tasks). They run the simulator."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
from rich.live import Live
from rich.progress import Progress
from rich.table import Table

from aia_engine.cli.common import CliError, console, err_console
from aia_engine.data.episode import episode_files, episode_path, save_episode
from aia_engine.render.halfblock import HalfBlockEncoder
from aia_engine.tasks.env import TaskEnv
from aia_engine.tasks.registry import task_class, task_names
from aia_engine.teach.demos import record_oracle_episode


def cmd_tasks(args: argparse.Namespace) -> int:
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
    out = Path(args.out)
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


def cmd_show(args: argparse.Namespace) -> int:
    """Watch the oracle perform tasks, wrist and scene views side by side."""
    tasks = args.task or task_names()
    if not console.is_terminal:
        # No terminal to animate: record one episode per task and summarise it.
        for task in tasks:
            env = TaskEnv(task)
            ep = record_oracle_episode(env, args.seed)
            env.close()
            console.print(f"{task}: {'success' if ep.success else 'failure'} in {ep.length} steps")
        return 0
    encoder = HalfBlockEncoder()
    with Live(console=console, auto_refresh=False) as live:
        for task in tasks:
            names = task_class(task).stage_names
            env = TaskEnv(task, scene_camera=True)
            obs = env.reset(args.seed)
            for step in range(env.max_steps + 1):
                grid = Table.grid(padding=(0, 2))
                grid.add_row(encoder.picture(obs.rgb, 48), encoder.picture(obs.scene, 64))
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
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for task in args.task or task_names():
        env = TaskEnv(task, scene_camera=True)
        obs = env.reset(args.seed)
        env.close()
        for view, rgb in (("wrist", obs.rgb), ("scene", obs.scene)):
            path = out / f"{task}_{view}.png"
            if not cv2.imwrite(str(path), rgb[:, :, ::-1]):
                raise CliError(f"could not write {path}")
            console.print(f"wrote {path}")
    return 0
