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

# Episode files: what the reader checks in the zip's directory and the arrays' .npy headers before
# it inflates anything (frames are 128x128x3; the scene camera records 192x144).
MAX_STAGES = 16  # sub-stages of a task
MAX_SCENE_SIDE = 512  # pixels, each side of a scene-camera frame
MAX_EPISODE_HEADER_BYTES = 1 << 20  # the JSON header array
MAX_EPISODE_MEMBERS = 16  # arrays in one episode file (8 are written)

# Checkpoints: the file is read whole, its header parsed as JSON (real ones: about 4 MB and 0.2 MB).
MAX_CHECKPOINT_BYTES = 256 << 20
MAX_CHECKPOINT_HEADER_BYTES = 16 << 20
MAX_JSON_DEPTH = 32  # nesting of the checkpoint's header and metadata (real ones: 4)
MAX_NETWORK_WIDTH = 4096  # each size in a checkpoint's network config (real ones: at most 256)

# Training and benchmarks from the command line.
MAX_EPOCHS = MAX_FINETUNE_EPOCHS
MAX_BATCH_SIZE = 64  # episodes per batch: 64 of 300 steps are 0.9 GB of frames
MAX_BENCH_STEPS = 100_000  # control steps of `aia bench step`
MAX_BENCH_REPEATS = 1000  # repeats of `bench policy`, key presses of `bench latency`
MAX_RETRAIN_FACTOR = 100  # `bench retrain --long-factor`
MAX_RETRIES = 10  # `bench sweep --retries`
MAX_SWEEP_SEEDS = 100  # seeds given to `bench sweep --seeds`
