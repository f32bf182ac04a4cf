"""The benchmarks' parsers: `aia bench step`, `policy`, `eval`, `compare`, `retrain`, `oracle`, and
the sweeps that reproduce the paper: `sweep`, `report`, `archive`, `presets`, `scaling` (run by
aia_engine.cli.bench_commands, which measures and runs, and aia_engine.cli.bench_results_commands,
which reads what is on disk)."""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable

from aia_engine import limits
from aia_engine.cli.common import Command, count, method_name, output_file, seed_int, task_name, teacher_name
from aia_engine.data.session import SessionSpec

DEFAULT_SWEEP_DIR = "sweeps"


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


def _commit(text: str) -> str:
    """A git commit id, as `git rev-parse --short` prints it (4 to 40 hex digits)."""
    if not re.fullmatch(r"[0-9a-f]{4,40}", text):
        raise argparse.ArgumentTypeError(
            f"not a commit id: {text!r}; give what `git rev-parse --short HEAD` prints in the sweep's worktree"
        )
    return text


def _runs(parse_runs: Callable[[str], list[tuple[str, int]]]):
    """An argparse type: ``EXECUTOR:WORKERS,...`` as ``parse_runs`` reads it, each at most
    MAX_WORKERS workers."""

    def parse(text: str) -> list[tuple[str, int]]:
        try:
            runs = parse_runs(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        for name, workers in runs:
            if workers > limits.MAX_WORKERS:
                raise argparse.ArgumentTypeError(f"{name}:{workers}: at most {limits.MAX_WORKERS} workers")
        return runs

    return parse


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
    # Imported as the parser is built: the app imports this module, and takes from the engine only
    # the protocol, the command line and the data readers (tests/test_border.py).
    from aia_engine.bench.sweep.config import DEFAULT_SCALING_RUNS as DEFAULT_RUNS, EXECUTORS, parse_runs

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
    sw.set_defaults(func=Command("aia_engine.cli.bench_commands:cmd_bench_sweep"))

    rep = bench_sub.add_parser("report", help="tables and figures of sweeps, beside the paper's")
    rep.add_argument("sweep_dirs", nargs="+", metavar="SWEEPDIR", help="sweep directories")
    rep.add_argument("--out", default="docs/results", help="where the Markdown, JSON and SVG go")
    rep.add_argument("--sweep", action="append",
                     help="only this sweep (repeatable; default: every sweep run into SWEEPDIR)")
    rep.set_defaults(func=Command("aia_engine.cli.bench_results_commands:cmd_bench_report"))

    arc = bench_sub.add_parser(
        "archive", help="copy a sweep's results, without its sessions, to commit or resume from"
    )
    arc.add_argument("sweep_dir", metavar="SWEEPDIR", help="the sweep directory")
    arc.add_argument("--out", required=True,
                     help="where the manifests and each finished cell's result.json and log go")
    arc.add_argument("--commit", type=_commit,
                     help="the commit of the code the sweep ran: each newly archived result names it")
    arc.set_defaults(func=Command("aia_engine.cli.bench_results_commands:cmd_bench_archive"))

    pk = bench_sub.add_parser(
        "pack", help="a stopped sweep's unfinished cells and bases as one file, to resume elsewhere"
    )
    pk.add_argument("sweep_dir", metavar="SWEEPDIR", help="the sweep directory (no sweep running)")
    pk.add_argument("--out", required=True, type=output_file, help="the file to write (a .tar.gz)")
    pk.add_argument("--commit", type=_commit, help="the commit of the code the sweep ran")
    pk.set_defaults(func=Command("aia_engine.cli.bench_results_commands:cmd_bench_pack"))

    up = bench_sub.add_parser("unpack", help="add a pack's unfinished cells and bases to a sweep directory")
    up.add_argument("pack", metavar="PACK", help="a file written by `aia bench pack`")
    up.add_argument("--dir", required=True, help="the sweep directory to resume (a copy of its archive)")
    up.add_argument("--commit", type=_commit,
                    help="refuse a pack made at another commit than this one (the worktree's)")
    up.set_defaults(func=Command("aia_engine.cli.bench_results_commands:cmd_bench_unpack"))

    cost = bench_sub.add_parser("cost", help="where a sweep's time went: each phase of every base and cell")
    cost.add_argument("sweep_dir", metavar="SWEEPDIR", help="a sweep directory or its archive (it reads the sessions' journals)")
    cost.add_argument("--json", type=output_file, help="also write every figure to this JSON file")
    cost.set_defaults(func=Command("aia_engine.cli.bench_results_commands:cmd_bench_cost"))

    pre = bench_sub.add_parser("presets", help="the sweep presets and their cell counts")
    pre.set_defaults(func=Command("aia_engine.cli.bench_results_commands:cmd_bench_presets"))

    sc = bench_sub.add_parser(
        "scaling", help="wall time of one sweep on 1 and 2 local workers and on Ray"
    )
    _add_selection(sc)
    sc.add_argument("--dir", required=True, help="a new directory; each run gets its own in it")
    default_runs = ",".join(f"{n}:{w}" for n, w in DEFAULT_RUNS)
    sc.add_argument("--runs", type=_runs(parse_runs), default=list(DEFAULT_RUNS),
                    help=f"EXECUTOR:WORKERS,... (WORKERS 1-{limits.MAX_WORKERS}; default {default_runs})")
    sc.add_argument("--json", help="also write the figures to this JSON file")
    sc.set_defaults(func=Command("aia_engine.cli.bench_commands:cmd_bench_scaling"))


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
    step.set_defaults(func=Command("aia_engine.cli.bench_commands:cmd_bench_step"))
    pol = bench_sub.add_parser("policy", help="training throughput against a naive loop; inference time")
    pol.add_argument("--repeats", type=count(limits.MAX_BENCH_REPEATS), default=5,
                     help=f"1-{limits.MAX_BENCH_REPEATS}")
    pol.add_argument("--json", help="also write the figures to this JSON file")
    pol.set_defaults(func=Command("aia_engine.cli.bench_commands:cmd_bench_policy"))
    bev = bench_sub.add_parser("eval", help="evaluation episodes/s with 1 and 2 workers")
    bev.add_argument("--task", type=task_name, default="push_button")
    bev.add_argument("--checkpoint", help="checkpoint to run (default: an untrained policy)")
    bev.add_argument("--episodes", type=count(limits.MAX_EVAL_EPISODES), default=8,
                     help=f"1-{limits.MAX_EVAL_EPISODES}")
    bev.add_argument("--json", help="also write the figures to this JSON file")
    bev.set_defaults(func=Command("aia_engine.cli.bench_commands:cmd_bench_eval"))
    cmp_ = bench_sub.add_parser("compare", help="success per round across sessions (BC-N, CEIL, AIA, ...)")
    cmp_.add_argument("sessions", nargs="+", help="session directories")
    cmp_.add_argument("--out", default="docs/results/first_comparison.md", help="Markdown file (JSON beside it)")
    cmp_.add_argument("--note", help="a paragraph on the protocol, put above the table")
    cmp_.set_defaults(func=Command("aia_engine.cli.bench_results_commands:cmd_bench_compare"))
    rt = bench_sub.add_parser("retrain", help="fine-tuning time and loss between rounds")
    rt.add_argument("--task", type=task_name, default="pick_and_lift")
    rt.add_argument("--epochs", type=count(limits.MAX_EPOCHS), default=15,
                    help=f"epochs of the short schedule (1-{limits.MAX_EPOCHS})")
    rt.add_argument("--long-factor", type=count(limits.MAX_RETRAIN_FACTOR), default=5,
                    help=f"the long schedule's multiple (1-{limits.MAX_RETRAIN_FACTOR})")
    rt.add_argument("--method", type=method_name, help="process the episodes as this method does (e.g. aia)")
    rt.add_argument("--json", help="also write the figures to this JSON file")
    rt.set_defaults(func=Command("aia_engine.cli.bench_commands:cmd_bench_retrain"))
    pt = bench_sub.add_parser("pretrain", help="pre-training loss: the session's updates against a longer schedule")
    pt.add_argument("--task", type=task_name, default="pick_and_lift")
    pt.add_argument("--updates", type=count(limits.MAX_PRETRAIN_UPDATES), default=SessionSpec.pretrain_updates,
                    help="updates of the short schedule (default: a session's, %(default)s)")
    pt.add_argument("--long-factor", type=count(limits.MAX_RETRAIN_FACTOR), default=2,
                    help=f"the long schedule's multiple (1-{limits.MAX_RETRAIN_FACTOR})")
    pt.add_argument("--method", type=method_name, default="ceil", help="process the demonstrations as this method does")
    pt.add_argument("--seed", type=count(2**31 - 1, lowest=0), default=0, help="the training seed")
    pt.add_argument("--json", type=output_file, help="also write the figures to this JSON file")
    pt.set_defaults(func=Command("aia_engine.cli.bench_commands:cmd_bench_pretrain"))
    oracle = bench_sub.add_parser("oracle", help="oracle success, plain and from perturbed states")
    oracle.add_argument("--task", type=task_name, action="append", help="task (repeatable; default all)")
    oracle.add_argument("--episodes", type=count(limits.MAX_EVAL_EPISODES), default=50,
                        help=f"1-{limits.MAX_EVAL_EPISODES}")
    oracle.add_argument("--seed", type=seed_int, default=0,
                        help="benchmark seed: picks held-out scenes no test or session uses")
    oracle.add_argument("--teacher", type=teacher_name,
                        help="a scripted teacher's proactive demonstrations instead of the oracle's own "
                             "steps (expert, typical or novice)")
    oracle.add_argument("--json", help="also write the figures to this JSON file")
    oracle.set_defaults(func=Command("aia_engine.cli.bench_commands:cmd_bench_oracle"))
    _add_sweep_parsers(bench_sub)
    return bench_sub
