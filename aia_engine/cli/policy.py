"""The policy commands' parsers: `aia train` and `aia eval` (run by aia_engine.cli.policy_commands)."""

from __future__ import annotations

import argparse

from aia_engine import limits
from aia_engine.cli.common import (
    Command, count, existing_dir, existing_file, fraction, output_file, positive_float, seed_int, task_name,
)


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add `train` and `eval`."""
    # Imported as the parser is built: the app imports this module, and takes from the engine only
    # the protocol, the command line and the data readers (tests/test_border.py).
    from aia_engine.policy.config import TrainConfig

    train_defaults = TrainConfig()

    train = sub.add_parser("train", help="train a policy by behavioural cloning from episode directories")
    train.add_argument("episodes", nargs="+", type=existing_dir, help="directories of episode files")
    train.add_argument("--out", type=output_file, required=True, help="checkpoint file to write (.safetensors)")
    train.add_argument("--init", type=existing_file, help="fine-tune this checkpoint instead of starting from scratch")
    train.add_argument("--epochs", type=count(limits.MAX_EPOCHS), default=train_defaults.epochs,
                       help=f"passes over the episodes (1-{limits.MAX_EPOCHS})")
    train.add_argument("--batch-size", type=count(limits.MAX_BATCH_SIZE), default=train_defaults.batch_size,
                       help=f"episodes per batch (1-{limits.MAX_BATCH_SIZE})")
    train.add_argument("--lr", type=positive_float, default=train_defaults.lr)
    train.add_argument("--val-fraction", type=fraction, default=0.1, help="episodes held out for validation")
    train.add_argument("--seed", type=seed_int, default=0)
    train.set_defaults(func=Command("aia_engine.cli.policy_commands:cmd_train"))

    ev = sub.add_parser("eval", help="evaluate a checkpoint on held-out seeds")
    ev.add_argument("checkpoint", nargs="?", type=existing_file, help="checkpoint file (.safetensors)")
    ev.add_argument("--oracle", action="store_true", help="evaluate the task's oracle instead")
    ev.add_argument("--task", type=task_name, help="task (default: the checkpoint's)")
    ev.add_argument("--episodes", type=count(limits.MAX_EVAL_EPISODES), default=50,
                    help=f"evaluation episodes (1-{limits.MAX_EVAL_EPISODES})")
    ev.add_argument("--seed", type=seed_int, default=0, help="evaluation seed set")
    ev.add_argument("--workers", type=count(limits.MAX_WORKERS), default=1,
                    help=f"parallel worker processes (1-{limits.MAX_WORKERS}; never more than --episodes)")
    ev.add_argument("--json", type=output_file, help="also write the report to this JSON file")
    ev.set_defaults(func=Command("aia_engine.cli.policy_commands:cmd_eval"))
