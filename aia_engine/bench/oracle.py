"""How good the oracles are: success from the start state and after random perturbation, and
how long their demonstrations run; and, with a teacher profile, how good that scripted
teacher's proactive demonstrations are (the oracle's steps as the teacher makes them: its
transition, its noise), as Fig. 6d's proactive protocol needs them.

The benchmark's scenes come from a seed range of their own (``oracle_seed``), apart from the
small seeds the tests use, the demonstration seeds a person types, and the teaching and
evaluation ranges (``aia_engine.data.seeds``): a figure measured here is a held-out one.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.demos import perturb, record_oracle_episode
from aia_engine.teach.events import Move
from aia_engine.teach.simulated import SimulatedHuman, profile

PERTURB_RANGE = (10, 40)  # random actions before the oracle takes over
ORACLE_BASE = 1_500_000_000  # between the teaching and the evaluation seed ranges
ORACLE_RANGE = 100_000_000


def oracle_seed(seed: int, index: int) -> int:
    """The scene seed of the benchmark's ``index``-th episode for benchmark seed ``seed``."""
    return ORACLE_BASE + (seed * 100_000 + index) % ORACLE_RANGE


@dataclass
class OracleReport:
    task: str
    demonstrator: str  # "oracle", or the scripted teacher's profile
    episodes: int
    seeds: list[int]
    success_rate: float
    perturbed_success_rate: float
    median_length: float
    min_length: int
    max_length: int
    max_steps: int
    stage_rates: list[float]
    demo_seconds: float | None  # recording one oracle demonstration, cameras included
    lengths: list[int]
    failed_seeds: list[int]
    perturbed_failed_seeds: list[int]

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def run_oracle(
    env: TaskEnv, seed: int, perturb_steps: int = 0, teacher: SimulatedHuman | None = None
) -> tuple[int, bool, np.ndarray]:
    """One oracle episode (nothing recorded), or with ``teacher`` one proactive demonstration
    by it, in control from the first step after any perturbation: its length, success and the
    stages reached."""
    env.reset(seed)
    if perturb_steps:
        perturb(env, np.random.default_rng([seed, perturb_steps]), perturb_steps)
    if teacher:
        teacher.reset(env, seed)
    result = None
    for _ in range(env.max_steps):
        action = env.oracle_action() if teacher is None else demonstrated_action(env, teacher)
        result = env.step(action)
        if result.done:
            break
    return env.steps, bool(result.success), result.stages


def demonstrated_action(env: TaskEnv, teacher: SimulatedHuman) -> np.ndarray:
    """The teacher's command in control as a joint action, or holding still without one."""
    still = env.hold_still_action()
    moves = [e for e in teacher.events(env, still, in_control=True) if isinstance(e, Move)]
    return env.command_action(moves[-1].dpos, moves[-1].dyaw, moves[-1].gripper) if moves else still


def check_oracle(
    task: str, episodes: int = 50, seed: int = 0, progress: Callable[[], None] | None = None,
    teacher: str | None = None,
) -> OracleReport:
    """Run ``episodes`` plain and ``episodes`` perturbed oracle episodes on the held-out scenes
    ``oracle_seed(seed, 0..episodes-1)``, without cameras; time one recorded demonstration.
    With ``teacher`` (a profile name), each episode is that scripted teacher's proactive
    demonstration instead."""
    demonstrator = None if teacher is None else SimulatedHuman(profile(teacher), demonstrates=True)
    seeds = [oracle_seed(seed, i) for i in range(episodes)]
    rng = np.random.default_rng(seed)
    env = TaskEnv(task, wrist_camera=False)
    lengths, successes, perturbed, stages = [], [], [], []
    try:
        for s in seeds:
            length, ok, reached = run_oracle(env, s, teacher=demonstrator)
            lengths.append(length)
            successes.append(ok)
            stages.append(reached)
            k = int(rng.integers(PERTURB_RANGE[0], PERTURB_RANGE[1] + 1))
            perturbed.append(run_oracle(env, s, perturb_steps=k, teacher=demonstrator)[1])
            if progress:
                progress()
    finally:
        env.close()
    demo_seconds = None if teacher else round(recording_seconds(task, seeds[0]), 2)
    return OracleReport(
        task=task,
        demonstrator=teacher or "oracle",
        episodes=episodes,
        seeds=[seeds[0], seeds[-1]],
        success_rate=float(np.mean(successes)),
        perturbed_success_rate=float(np.mean(perturbed)),
        median_length=float(np.median(lengths)),
        min_length=int(np.min(lengths)),
        max_length=int(np.max(lengths)),
        max_steps=env.max_steps,
        stage_rates=np.mean(stages, axis=0).round(4).tolist(),
        demo_seconds=demo_seconds,
        lengths=[int(n) for n in lengths],
        failed_seeds=[s for s, ok in zip(seeds, successes) if not ok],
        perturbed_failed_seeds=[s for s, ok in zip(seeds, perturbed) if not ok],
    )


def recording_seconds(task: str, seed: int) -> float:
    """Seconds to record one oracle demonstration of ``task``, cameras included."""
    recording = TaskEnv(task)
    try:
        t0 = time.perf_counter()
        record_oracle_episode(recording, seed)
        return time.perf_counter() - t0
    finally:
        recording.close()
