"""Evaluation episodes kept for review: which steps are kept, that keeping them changes no outcome
and no evaluation record, where a session keeps them, and that a round whose evaluation comes
from the work cache has them too (from the cache, or run again alone)."""

from __future__ import annotations

import json
import shutil
from types import SimpleNamespace

import numpy as np
import pytest

from aia_engine.data.episode import load_episode
from aia_engine.data.journal import read_journal
from aia_engine.data.session import SessionSpec
from aia_engine.policy.cache import WorkCache
from aia_engine.policy.evaluate import StepKeeper, evaluate, run_episode
from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.loop import Progress, run_session
from aia_engine.teach.sessions import create_session
from aia_engine.teach.simulated import teacher_for
from aia_tui.sessions import kept_steps

RECORD_FIELDS = ["episodes", "episodes_per_second", "interval95", "mean_length", "outcomes", "seconds",
                 "stage_names", "stage_rates", "success_rate", "task", "workers"]


def fake_step(t: int):
    obs = SimpleNamespace(rgb=np.full((128, 128, 3), t, np.uint8), scene=np.full((6, 8, 3), t, np.uint8),
                          proprio=np.full(8, t, np.float32))
    result = SimpleNamespace(action=np.full(8, -t, np.float32), stages=np.array([t >= 2, t >= 5]))
    return obs, result


@pytest.mark.parametrize("length, every, steps", [(7, 3, [0, 3, 6]), (8, 3, [0, 3, 6, 7]), (1, 2, [0]),
                                                  (5, 1, [0, 1, 2, 3, 4])])
def test_a_kept_episode_holds_every_nth_step_and_the_last(length, every, steps):
    rendered = []  # the step of each scene frame rendered (an off-stride last one: after the loop)

    def scene():
        rendered.append(t)
        return np.full((6, 8, 3), t, np.uint8)

    keeper = StepKeeper(every, scene)
    for t in range(length):
        obs, result = fake_step(t)
        keeper.before(t, obs)
        keeper.after(t, obs, result)
    outcome = SimpleNamespace(seed=11, success=True, length=length)
    episode = keeper.episode("push_button", ("a", "b"), outcome, index=2)
    assert episode.frames[:, 0, 0, 0].tolist() == steps and episode.actions[:, 0].tolist() == [-t for t in steps]
    assert episode.scene_frames[:, 0, 0, 0].tolist() == steps and episode.stages[-1].tolist() == [length > 2, length > 5]
    assert len(rendered) == len(steps)  # the scene is rendered on the kept steps only
    assert episode.info == {"evaluation": {"index": 2, "every": every, "length": length}}
    assert kept_steps(length, every) == steps  # the review's reader agrees
    with pytest.raises(ValueError, match="keep_every must be from 1 to 300"):
        StepKeeper(0, scene)


def test_keeping_episodes_changes_no_outcome_and_no_frame():
    """A kept episode runs in an environment that also renders the scene camera: its outcome, and
    every wrist frame and action it keeps, are those of the same episode run without it."""
    plain = evaluate("push_button", None, 2, seed=4)
    kept = evaluate("push_button", None, 2, seed=4, keep=1, keep_every=3)
    assert [o.__dict__ for o in kept.outcomes] == [o.__dict__ for o in plain.outcomes]
    assert kept.as_dict().keys() == plain.as_dict().keys() and len(kept.kept) == 1 and not plain.kept
    episode = kept.kept[0]
    assert episode.seed == plain.outcomes[0].seed and episode.success == plain.outcomes[0].success
    assert episode.scene_frames is not None and episode.scene_frames.shape[1:] == (96, 128, 3)
    steps = kept_steps(plain.outcomes[0].length, 3)
    assert episode.length == len(steps)
    env = TaskEnv("push_button")  # no scene camera
    from aia_engine.policy.actor import OracleActor

    seen = {}
    watcher = SimpleNamespace(before=lambda t, obs: None,
                              after=lambda t, obs, result: seen.__setitem__(t, (obs.rgb.copy(), result.action.copy())))
    run_episode(env, OracleActor(env), plain.outcomes[0].seed, watcher)
    env.close()
    assert np.array_equal(episode.frames, np.stack([seen[t][0] for t in steps]))
    assert np.array_equal(episode.actions, np.stack([seen[t][1] for t in steps]))


def test_kept_episodes_come_back_from_worker_processes_alike():
    one = evaluate("push_button", None, 2, seed=4, keep=2, keep_every=5, workers=1)
    two = evaluate("push_button", None, 2, seed=4, keep=2, keep_every=5, workers=2)
    assert two.workers == 2 and [o.__dict__ for o in two.outcomes] == [o.__dict__ for o in one.outcomes]
    for a, b in zip(one.kept, two.kept):
        assert a.info == b.info and np.array_equal(a.frames, b.frames) and np.array_equal(a.scene_frames, b.scene_frames)


def make_session(path, seed=0):
    spec = SessionSpec(task="push_button", method="ceil", teacher="typical", rounds=0, episodes_per_round=1,
                       initial_demos=2, seed=seed, eval_episodes=2, eval_workers=1, pretrain_updates=2,
                       finetune_epochs=1)
    return create_session(spec, path)


def run(path, **options):
    messages = []
    session = make_session(path, **options)
    run_session(session, teacher_for(session.spec), Progress(message=messages.append))
    return session, messages


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    """One session run from an empty work cache, and that cache as it left it: (session, cache)."""
    root = tmp_path_factory.mktemp("first")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("AIA_CACHE_DIR", str(root / "cache"))
        session, _ = run(root / "a")
    return session, root / "cache"


@pytest.fixture
def filled_cache(first, tmp_path, monkeypatch):
    """A copy of the cache ``first`` filled, as this test's own work cache (tests change it)."""
    shutil.copytree(first[1], tmp_path / "cache")
    monkeypatch.setenv("AIA_CACHE_DIR", str(tmp_path / "cache"))
    return first[0]


def kept_arrays(session, index):
    episode = load_episode(session.kept_eval_path(0, index))
    return episode.frames, episode.scene_frames, episode.actions, episode.info


def test_a_round_keeps_its_first_evaluation_episodes_and_its_record_keeps_its_fields(first):
    session, _ = first
    record = json.loads(session.eval_path(0).read_text())
    assert sorted(record) == RECORD_FIELDS  # tests/test_refactor_identity.py compares them
    event = session.state().evaluated[0]
    assert event["kept_episodes"] == 2 and event["from_cache"] is False
    for index, outcome in enumerate(record["outcomes"]):
        episode = load_episode(session.kept_eval_path(0, index))
        assert session.kept_eval_path(0, index).relative_to(session.path).as_posix() == \
            f"evals/round_00/episode_{index:05d}.npz"
        assert (episode.seed, episode.success) == (outcome["seed"], outcome["success"])
        assert episode.info == {"evaluation": {"index": index, "every": 2, "length": outcome["length"]}, "round": 0}
        assert episode.length == len(kept_steps(outcome["length"], 2))


def test_a_round_evaluated_from_the_cache_still_has_its_kept_episodes(filled_cache, tmp_path):
    first = filled_cache
    second, messages = run(tmp_path / "b")  # the same inputs: round 0 and its evaluation from the cache
    event = second.state().evaluated[0]
    assert event["from_cache"] is True and event["kept_episodes"] == 2
    assert second.eval_path(0).read_bytes() == first.eval_path(0).read_bytes()
    for index in range(2):
        assert second.kept_eval_path(0, index).read_bytes() == first.kept_eval_path(0, index).read_bytes()
    assert not any("again" in m for m in messages)
    # Without the cached episodes (an older cache, or removed) just those episodes run again, alike.
    shutil.rmtree(WorkCache("evaluation_episodes").directory)
    third, messages = run(tmp_path / "c")
    assert third.state().evaluated[0]["from_cache"] is True
    assert "round 0: ran 2 kept evaluation episode(s) again (not in the cache)" in messages
    assert third.eval_path(0).read_bytes() == first.eval_path(0).read_bytes()
    for index in range(2):
        for a, b in zip(kept_arrays(third, index), kept_arrays(first, index)):
            assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b
    # ... and put back: a fourth session copies them again.
    _, messages = run(tmp_path / "d")
    assert not any("again" in m for m in messages)


def test_a_damaged_cached_kept_episode_is_run_again(filled_cache, tmp_path):
    first = filled_cache
    directory = WorkCache("evaluation_episodes").directory
    content = next(p for p in directory.iterdir() if p.suffix == ".npz")
    content.write_bytes(content.read_bytes()[:-10] + b"0123456789")
    second, messages = run(tmp_path / "b")
    assert any("ignored the cached evaluation episode" in m and "SHA-256" in m for m in messages)
    assert "round 0: ran 1 kept evaluation episode(s) again (not in the cache)" in messages
    assert all(load_episode(second.kept_eval_path(0, i)).success == load_episode(first.kept_eval_path(0, i)).success
               for i in range(2))
    assert [e["event"] for e in read_journal(second.path / "journal.jsonl").events][-1] == "finished"


def test_a_session_started_from_a_base_shares_its_kept_round_0_episodes(first, tmp_path):
    """A sweep's method sessions start from their seed's base: its kept episodes are linked too."""
    from aia_engine.teach.sessions import create_from_base

    base, _ = first
    spec = SessionSpec(task="push_button", method="aia", teacher="typical", rounds=0, episodes_per_round=1,
                       initial_demos=2, seed=0, eval_episodes=2, eval_workers=1, pretrain_updates=2,
                       finetune_epochs=1)
    cell = create_from_base(spec, tmp_path / "cell", base)
    assert cell.state().evaluated[0]["kept_episodes"] == 2
    for index in range(2):
        assert cell.kept_eval_path(0, index).stat().st_ino == base.kept_eval_path(0, index).stat().st_ino
        assert load_episode(cell.kept_eval_path(0, index)).info["round"] == 0
