"""What a refactor must not change: a fixed-seed tiny session and one sweep cell, reduced to
digests of every checkpoint tensor, every recorded episode array and every evaluation record.

``tests/test_refactor_identity.py`` runs both and compares them with ``tests/data/fingerprint.json``.
The last bits hang on the instruction sets the CPU kernels are chosen for (torch's AVX2 or
AVX512 convolutions, numpy's SIMD loops): the file keeps one reference per such host, under
``host_signature()``. When a change is *meant* to change results (a method, a task, the
physics), rewrite this host's reference with ``python tests/fingerprint.py --write``, drop the
others (``--only-this-host``) and say so in the commit; ``--write`` on another kind of host,
at a commit whose results are known good, adds its reference.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
from safetensors.numpy import load_file

REFERENCE = Path(__file__).parent / "data" / "fingerprint.json"
SESSION_FLAGS = [
    "--task", "push_button", "--method", "aia", "--seed", "3", "--rounds", "2", "--episodes-per-round", "1",
    "--demos", "2", "--eval-episodes", "1", "--workers", "1", "--pretrain-updates", "2", "--finetune-epochs", "1",
]
CELL_SWEEP = """
description = "one cell, for the refactor fingerprint"
tasks = ["pick_and_lift"]
seeds = [1]
methods = ["ceil"]

[settings]
demos = 2
rounds = 1
episodes_per_round = 1
eval_episodes = 1
pretrain_updates = 2
finetune_epochs = 1
"""
# Evaluation fields that measure the machine, not the policy.
TIMING_FIELDS = {"seconds", "workers", "episodes_per_second"}


def _digest(array: np.ndarray) -> str:
    array = np.ascontiguousarray(array)
    return hashlib.sha256(f"{array.dtype}{array.shape}".encode() + array.tobytes()).hexdigest()[:16]


def session_fingerprint(path: Path) -> dict:
    """Digests of a session's results, by file and array name."""
    out: dict[str, dict] = {}
    for file in sorted((path / "checkpoints").glob("*.safetensors")):
        out[f"checkpoints/{file.name}"] = {k: _digest(v) for k, v in sorted(load_file(file).items())}
    for file in sorted((path / "episodes").glob("*.npz")):
        with np.load(file, allow_pickle=False) as data:
            out[f"episodes/{file.name}"] = {k: _digest(data[k]) for k in sorted(data.files)}
    for file in sorted((path / "evals").glob("*.json")):
        record = json.loads(file.read_text())
        out[f"evals/{file.name}"] = {k: v for k, v in sorted(record.items()) if k not in TIMING_FIELDS}
    return out


def one_training_thread() -> None:
    """Train on one thread whatever a config asks: with two, the last bits of the weights hang
    on how the CPU's kernels split a reduction between threads, which differs between machines
    of one instruction set (other cache sizes); on one thread they are the same on each."""
    import torch

    set_threads = torch.set_num_threads
    if getattr(set_threads, "pinned", False):
        return
    pinned = lambda _n: set_threads(1)  # noqa: E731
    pinned.pinned = True
    torch.set_num_threads = pinned


def host_signature() -> str:
    """The instruction sets that decide a result's last bits (aia_engine.data.host)."""
    from aia_engine.data.host import host_description, kernel_signature

    return kernel_signature(host_description())


def load_references() -> dict[str, dict]:
    """Host signature -> reference fingerprint."""
    return json.loads(REFERENCE.read_text())["hosts"]


def fingerprint(work: Path) -> dict:
    """Run the tiny session and the one-cell sweep under ``work`` and fingerprint both."""
    from aia_engine.cli import main

    one_training_thread()

    os.environ["AIA_CACHE_DIR"] = str(work / "cache")  # computed here, never copied from elsewhere
    session = work / "session"
    if main(["run", *SESSION_FLAGS, "--session", str(session)]) != 0:
        raise RuntimeError("the tiny session failed")
    sweep = work / "cell.toml"
    sweep.write_text(CELL_SWEEP)
    if main(["bench", "sweep", str(sweep), "--dir", str(work / "sweep"), "--workers", "1"]) != 0:
        raise RuntimeError("the one-cell sweep failed")
    return {
        "session": session_fingerprint(session),
        "cell": session_fingerprint(work / "sweep" / "cells" / "pick_and_lift" / "ceil" / "s1" / "session"),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"write this host's reference into {REFERENCE}")
    parser.add_argument("--only-this-host", action="store_true", help="with --write, drop the other hosts' references")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        found = fingerprint(Path(tmp))
    host = host_signature()
    if args.write:
        hosts = {} if args.only_this_host or not REFERENCE.exists() else load_references()
        hosts[host] = found
        REFERENCE.write_text(json.dumps({"hosts": hosts}, indent=1, sort_keys=True) + "\n")
        print(f"wrote the reference of {host} into {REFERENCE} ({len(hosts)} host(s))")
    else:
        sys.stdout.write(json.dumps({"hosts": {host: found}}, indent=1, sort_keys=True) + "\n")
