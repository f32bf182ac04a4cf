"""Upper bounds on every count a user or a file can give the studio.

A count from the command line, the start screen, ``session.json`` or an episode file's header is
checked against these before anything is allocated or started, so a typo or a crafted file gets a
clear refusal instead of exhausting the machine's memory or running without end. This module is
light (no numpy, torch or pybullet) so that every reader and parser can import it.
"""

from __future__ import annotations

MAX_EPISODE_STEPS = 300  # every task's step limit (CEILing's episodes run up to 300 steps)
MAX_ROUNDS = 50
MAX_EPISODES_PER_ROUND = 500
MAX_DEMOS = 1000
MAX_EVAL_EPISODES = 10_000
MAX_WORKERS = 64  # processes; a run also never starts more workers than it has episodes
MAX_PRETRAIN_UPDATES = 1_000_000
MAX_FINETUNE_EPOCHS = 10_000
MAX_SEED = 2**31 - 1
MAX_NAME_LENGTH = 120  # characters of a session name; file names allow 255 bytes
