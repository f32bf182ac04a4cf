"""How long an operator waits: Start pressed on the start screen, with its defaults, to the
first teaching step on screen ("AGENT in control"), in a real terminal (tmux), as a person
would see it. Cold: an empty work cache; warm: a second session on the same settings, which
takes its demonstrations and round 0 from the cache.

    python bench/first_episode.py [--cold N] [--warm N] [--json FILE]

Each run gets its own config directory and sessions directory; the warm runs share the cache
the first cold run filled. Reports each run and the medians.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
AIA = Path(sys.executable).with_name("aia")


def tmux(socket: Path, *args: str) -> str:
    return subprocess.run(["tmux", "-S", str(socket), *args], capture_output=True, text=True, check=True).stdout


def one_run(work: Path, cache: Path, name: str, timeout: float = 600.0) -> float:
    """Seconds from pressing Start to the first teaching step on screen."""
    socket = Path(tempfile.gettempdir()) / f"aia-first-{os.getpid()}-{name}.sock"
    env = (f"XDG_CONFIG_HOME={work / 'config'} AIA_CACHE_DIR={cache} AIA_SESSIONS_DIR={work / 'sessions'} "
           "TERM=xterm-256color COLORTERM=truecolor")
    command = f"cd {ROOT} && env -u COLUMNS -u LINES {env} {AIA} teach --graphics halfblock; sleep 30"
    tmux(socket, "new-session", "-d", "-s", name, "-x", "120", "-y", "36", command)
    try:
        deadline = time.monotonic() + 60
        while "Start (ctrl+s)" not in tmux(socket, "capture-pane", "-p", "-t", name) or \
                "Pre-train updates" not in tmux(socket, "capture-pane", "-p", "-t", name):
            if time.monotonic() > deadline:
                raise RuntimeError("the start screen never appeared:\n" + tmux(socket, "capture-pane", "-p", "-t", name))
            time.sleep(0.1)
        time.sleep(0.5)
        tmux(socket, "send-keys", "-t", name, "C-s")
        pressed = time.monotonic()
        while True:
            pane = tmux(socket, "capture-pane", "-p", "-t", name)
            if "AGENT in control" in pane:
                return time.monotonic() - pressed
            if "Traceback" in pane or "engine error" in pane or time.monotonic() - pressed > timeout:
                raise RuntimeError("no teaching step:\n" + pane)
            time.sleep(0.1)
    finally:
        subprocess.run(["tmux", "-S", str(socket), "kill-server"], capture_output=True)
        socket.unlink(missing_ok=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cold", type=int, default=2)
    parser.add_argument("--warm", type=int, default=3)
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args()
    results = {"cold_s": [], "warm_s": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        shared = tmp / "shared-cache"
        for i in range(args.cold):
            cache = shared if i == 0 else tmp / f"cold-cache-{i}"
            seconds = one_run(tmp / f"cold-{i}", cache, f"cold{i}")
            results["cold_s"].append(round(seconds, 1))
            print(f"cold {i + 1}: {seconds:.1f} s", flush=True)
        for i in range(args.warm):
            seconds = one_run(tmp / f"warm-{i}", shared, f"warm{i}")
            results["warm_s"].append(round(seconds, 1))
            print(f"warm {i + 1}: {seconds:.1f} s", flush=True)
    for kind in ("cold_s", "warm_s"):
        if results[kind]:
            results[kind.replace("_s", "_median_s")] = statistics.median(results[kind])
    print(json.dumps(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
