"""Key press to motion: how long from the app's ``move()`` until the engine has applied it.

A real engine process runs a tiny keyboard session at the control rate; the operator takes over
and presses a motion key at random moments (so presses fall anywhere between control ticks). A
press counts as applied when the status of the first step whose action used it reaches the
client: the round trip as the app sees it, through the real client (``aia_tui.client``, which is
standard library only, so measuring through it keeps the engine free of UI code).
"""

from __future__ import annotations

import random
import statistics
import tempfile
import time
from collections.abc import Callable

from aia_engine.protocol import Message, Status

GOAL_MS = 100.0
PRESS_TIMEOUT_S = 1.0


def measure_key_latency(
    presses: int = 60,
    task: str = "push_button",
    speed: float = 1.0,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Median (and spread) of ``presses`` key-press-to-motion round trips, in milliseconds."""
    from aia_tui.client import EngineClient

    say = progress or (lambda text: None)
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix="aia-latency-") as sessions:
        client = EngineClient.start_new(
            task=task, method="aia", teacher="keyboard", rounds=1, episodes_per_round=5, demos=1,
            eval_episodes=1, workers=1, pretrain_updates=1, finetune_epochs=1, seed=seed,
            speed=speed, sessions_dir=sessions,
        )
        watch = _Watch(client)
        try:
            say("starting a keyboard session (one demonstration, one update)")
            watch.until(lambda m: m.type == "status" and m.step is not None, timeout=300)
            say(f"measuring {presses} presses at {client.hello.control_hz * speed:g} Hz")
            unapplied = 0
            while len(client.move_latencies) < presses:
                if watch.last.control != "operator":
                    client.take_over()
                    watch.until(lambda m: m.type == "status" and m.control == "operator")
                time.sleep(rng.uniform(0.0, 0.1))  # a random phase against the control ticks
                seq = client.move((0.0, 0.005 * rng.choice((-1, 1)), 0.0), 0.0, 1.0)
                try:
                    watch.until(lambda m: m.type == "status" and m.applied_move == seq,
                                timeout=PRESS_TIMEOUT_S)
                except TimeoutError:
                    unapplied += 1  # the episode ended under the press
                    if unapplied > presses:
                        raise RuntimeError("the engine stopped applying moves") from None
            latencies_ms = sorted(1000.0 * s for s in client.move_latencies[:presses])
            hello = client.hello
        finally:
            client.close()
    return {
        "task": task,
        "presses": len(latencies_ms),
        "unapplied": unapplied,
        "control_hz": hello.control_hz * speed,
        "engine_step_hz": watch.step_rate(),
        "median_ms": statistics.median(latencies_ms),
        "p90_ms": latencies_ms[int(0.9 * (len(latencies_ms) - 1))],
        "min_ms": latencies_ms[0],
        "max_ms": latencies_ms[-1],
        "goal_ms": GOAL_MS,
        "samples_ms": [round(v, 2) for v in latencies_ms],
    }


class _Watch:
    """Reads the client's messages, remembering the last step status and when steps arrived."""

    def __init__(self, client) -> None:
        self.client = client
        self.last: Status | None = None
        self.step_times: list[tuple[int, int, float]] = []  # (episode, step, arrival)

    def until(self, predicate, timeout: float = 30.0) -> Message:
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            message = self.client.next_message(min(left, 0.1))
            if message is None:
                if not self.client.alive:
                    raise RuntimeError(f"the engine died:\n{self.client.stderr_tail()}")
                continue
            if message.type == "error":
                raise RuntimeError(f"the engine failed: {message.message}")
            if message.type == "status" and message.step is not None:
                self.last = message
                self.step_times.append((message.episode, message.step, time.monotonic()))
            if predicate(message):
                return message
        raise TimeoutError

    def step_rate(self) -> float | None:
        """Control steps per second, over the longest run of one episode's statuses."""
        by_episode: dict[int, list[float]] = {}
        for episode, _, arrival in self.step_times:
            by_episode.setdefault(episode, []).append(arrival)
        times = max(by_episode.values(), key=len, default=[])
        return (len(times) - 1) / (times[-1] - times[0]) if len(times) > 2 else None
