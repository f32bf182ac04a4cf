"""Every count the command line takes has a documented upper bound (aia_engine.limits): over it,
the command exits 2 naming the bound before anything is allocated or started, and --help says it."""

from __future__ import annotations

import resource
import subprocess
import sys

import pytest

from aia_engine import limits
from aia_tui.cli import build_parser  # the whole `aia` parser, the app's commands too

TRAIN = ("train", "episodes", "--out", "model.safetensors")
EVAL = ("eval", "--oracle", "--task", "push_button")
DEMOS = ("demos", "--task", "push_button", "--out", "demos")
SWEEP = ("bench", "sweep", "smoke")

COUNTS = [
    (TRAIN, "--epochs", limits.MAX_EPOCHS),
    (TRAIN, "--batch-size", limits.MAX_BATCH_SIZE),
    (EVAL, "--episodes", limits.MAX_EVAL_EPISODES),
    (EVAL, "--workers", limits.MAX_WORKERS),
    (DEMOS, "--n", limits.MAX_DEMOS),
    (("bench", "step"), "--steps", limits.MAX_BENCH_STEPS),
    (("bench", "policy"), "--repeats", limits.MAX_BENCH_REPEATS),
    (("bench", "eval"), "--episodes", limits.MAX_EVAL_EPISODES),
    (("bench", "latency"), "--presses", limits.MAX_BENCH_REPEATS),
    (("bench", "retrain"), "--epochs", limits.MAX_EPOCHS),
    (("bench", "retrain"), "--long-factor", limits.MAX_RETRAIN_FACTOR),
    (("bench", "oracle"), "--episodes", limits.MAX_EVAL_EPISODES),
    (SWEEP, "--demos", limits.MAX_DEMOS),
    (SWEEP, "--rounds", limits.MAX_ROUNDS),
    (SWEEP, "--episodes-per-round", limits.MAX_EPISODES_PER_ROUND),
    (SWEEP, "--eval-episodes", limits.MAX_EVAL_EPISODES),
    (SWEEP, "--pretrain-updates", limits.MAX_PRETRAIN_UPDATES),
    (SWEEP, "--finetune-epochs", limits.MAX_FINETUNE_EPOCHS),
    (SWEEP, "--workers", limits.MAX_WORKERS),
    (SWEEP, "--eval-workers", limits.MAX_WORKERS),
    (("bench", "scaling", "smoke", "--dir", "d"), "--demos", limits.MAX_DEMOS),
]


def parse(args) -> None:
    build_parser().parse_args(list(args))


@pytest.mark.parametrize(("command", "flag", "bound"), COUNTS, ids=[f"{' '.join(c[:2])} {f}" for c, f, _ in COUNTS])
def test_a_count_over_its_bound_is_a_usage_error_naming_the_bound(command, flag, bound, capsys, monkeypatch,
                                                                    tmp_path):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "episodes").mkdir()  # train's episode directories must exist
    parse([*command, flag, str(bound)])
    for wrong in (bound + 1, 0, 10**11):
        with pytest.raises(SystemExit) as exit_:
            parse([*command, flag, str(wrong)])
        assert exit_.value.code == 2
        assert f"argument {flag}: must be a whole number from 1 to {bound}, got '{wrong}'" in capsys.readouterr().err
    monkeypatch.setenv("COLUMNS", "1000")  # argparse wraps help to the terminal, at hyphens too
    with pytest.raises(SystemExit):
        parse([*command, "--help"])
    options = " ".join(capsys.readouterr().out.split()).split("options:")[1]
    assert f"1-{bound}" in options.split(f" {flag} ")[1].split(" --")[0]  # in the flag's own help


def test_sweep_retries_seeds_and_scaling_runs_are_bounded(capsys):
    parse([*SWEEP, "--retries", "0"])
    for args, message in (
        ([*SWEEP, "--retries", str(limits.MAX_RETRIES + 1)], f"from 0 to {limits.MAX_RETRIES}"),
        ([*SWEEP, "--seeds", ",".join(map(str, range(limits.MAX_SWEEP_SEEDS + 1)))],
         f"at most {limits.MAX_SWEEP_SEEDS} seeds, got {limits.MAX_SWEEP_SEEDS + 1}"),
        (["bench", "scaling", "smoke", "--dir", "d", "--runs", f"local:{limits.MAX_WORKERS + 1}"],
         f"local:{limits.MAX_WORKERS + 1}: at most {limits.MAX_WORKERS} workers"),
    ):
        with pytest.raises(SystemExit) as exit_:
            parse(args)
        assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_aia_eval_of_a_hundred_billion_episodes_exits_2_naming_the_bound():
    """As the issue ran it, in a child process with 2 GiB of address space: without the bound it
    would build a list of 10**11 seeds and be stopped by the limit instead of the machine."""

    def limit_memory() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))

    result = subprocess.run([sys.executable, "-m", "aia_engine.cli", *EVAL, "--episodes", "100000000000"],
                            capture_output=True, text=True, preexec_fn=limit_memory, timeout=300)
    assert result.returncode == 2, result.stderr
    assert (f"argument --episodes: must be a whole number from 1 to {limits.MAX_EVAL_EPISODES}, "
            "got '100000000000'") in result.stderr
    assert "Traceback" not in result.stderr
