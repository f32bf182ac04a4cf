"""The six tasks: oracles succeed, stages are cumulative, seeds reproduce, the target is in view."""

import numpy as np
import pytest

from aia_engine.sim.panda import CONTROL_DT
from aia_engine.tasks.base import CORRECT_TRAJECTORY, MAX_JOINT_SPEED
from aia_engine.tasks.env import TaskEnv
from aia_engine.tasks.registry import task_names
from aia_engine.teach.demos import record_oracle_episode

TASKS = task_names()


@pytest.fixture(scope="module", params=TASKS)
def env(request):
    env = TaskEnv(request.param)
    yield env
    env.close()


@pytest.fixture(scope="module")
def blind_env(env):
    """The same task without cameras: the oracle never looks at images, and rendering would
    be most of the cost of these 100-250-step episodes."""
    blind = TaskEnv(env.task.name, wrist_camera=False)
    yield blind
    blind.close()


def test_all_six_tasks_are_registered():
    assert TASKS == [
        "pick_and_lift", "push_button", "close_microwave",
        "take_lid_off_saucepan", "unplug_charger", "put_rubbish_in_bin",
    ]


def test_stage_names_start_with_correct_trajectory(env):
    assert env.stage_names[0] == CORRECT_TRAJECTORY
    assert len(env.stage_names) == len(set(env.stage_names)) >= 3


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_oracle_succeeds_and_stages_are_cumulative(blind_env, seed):
    env = blind_env
    ep = record_oracle_episode(env, seed)
    assert ep.success, f"{env.task.name} oracle failed on seed {seed}"
    assert ep.length <= env.max_steps
    # RLBench's time scale (PutRubbishInBin ~153 steps at 20 Hz): on seed 0 here, as medians
    # over held-out scenes in `aia bench oracle` (single scenes of push_button run 86-110).
    if seed == 0:
        assert 100 <= ep.length <= 250, f"{env.task.name} seed {seed}: {ep.length} steps"
    assert np.abs(ep.actions[:, :7]).max() <= MAX_JOINT_SPEED * CONTROL_DT + 1e-6
    # Success implies the last stage (and so every stage).
    assert ep.stages_reached.all()
    # Cumulative: stage k reached implies stages < k reached, at every step ...
    for row in ep.stages:
        k = int(row.sum())
        assert row[:k].all() and not row[k:].any()
    # ... and once reached, a stage stays reached.
    assert (np.diff(ep.stages.astype(int), axis=0) >= 0).all()


def test_same_seed_gives_identical_state_and_trajectory(env, blind_env):
    np.testing.assert_array_equal(env.reset(11).rgb, env.reset(11).rgb)
    a = record_oracle_episode(blind_env, 11)
    b = record_oracle_episode(blind_env, 11)
    np.testing.assert_array_equal(a.proprio, b.proprio)
    np.testing.assert_array_equal(a.actions, b.actions)
    assert not np.array_equal(env.reset(11).rgb, env.reset(12).rgb), "different seeds should differ"


@pytest.mark.parametrize("seed", range(5))
def test_first_wrist_frame_shows_the_target(env, seed):
    env.reset(seed)
    mask = env.wrist.render(segmentation=True).segmentation
    for body in env.task.target_bodies():
        pixels = int((mask == body).sum())
        assert pixels >= 20, f"{env.task.name} seed {seed}: target body {body} covers {pixels} px"


def test_oracle_takes_over_from_perturbed_states(blind_env):
    env = blind_env
    results = [record_oracle_episode(env, seed, perturb_steps=10 + 10 * seed).success for seed in range(4)]
    assert sum(results) >= 3, f"{env.task.name}: perturbed successes {results}"
