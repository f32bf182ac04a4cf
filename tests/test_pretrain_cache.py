"""Round 0 (and the demonstrations) from the work cache: reused bit for bit on the same inputs,
missed on other inputs, never trusted when damaged."""

import json
import os
import shutil
import threading

import pytest
import torch
from safetensors.torch import load_file

from aia_engine.data.journal import read_journal
from aia_engine.data.session import SessionSpec
from aia_engine.data.locations import CACHE_ENV_VAR as ENV_VAR, cache_dir
from aia_engine.policy.cache import WorkCache, digest
from aia_engine.teach.loop import run_session
from aia_engine.teach.methods import method
from aia_engine.teach.sessions import create_session
from aia_engine.teach.simulated import teacher_for


def make_session(path, method_name="ceil", seed=0, updates=2, rounds=0):
    spec = SessionSpec(task="push_button", method=method_name, teacher="typical", rounds=rounds, episodes_per_round=1,
                       initial_demos=2, seed=seed, eval_episodes=1, eval_workers=1, pretrain_updates=updates,
                       finetune_epochs=1)
    return create_session(spec, path)


def run(path, **options):
    session = make_session(path, **options)
    run_session(session, teacher_for(session.spec))
    return session


def trained0(session) -> dict:
    return next(e for e in read_journal(session.path / "journal.jsonl").events
                if e["event"] == "trained" and e["round"] == 0)


def demo_events(session) -> list[dict]:
    return [e for e in read_journal(session.path / "journal.jsonl").events if e["event"] == "demo_saved"]


def tensors(session) -> dict:
    return load_file(session.checkpoint_path(0))


def assert_same_tensors(a: dict, b: dict) -> None:
    """Bit for bit (a live state dict's tensors may be channels-last, so compared contiguous)."""
    assert a.keys() == b.keys()
    for name in a:
        x, y = a[name].contiguous(), b[name].contiguous()
        assert x.dtype == y.dtype and x.shape == y.shape
        assert x.view(-1).view(torch.uint8).equal(y.view(-1).view(torch.uint8)), name


def test_cache_dir_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"
    monkeypatch.delenv(ENV_VAR)
    assert cache_dir().name == "aia-studio"


def test_the_simulators_light_robot_model_is_cached_there_too(tmp_path, monkeypatch):
    from aia_engine.sim.panda import light_urdf

    monkeypatch.setenv(ENV_VAR, str(tmp_path / "c"))
    urdf = light_urdf()
    assert urdf.parent == tmp_path / "c" and urdf.name.startswith("panda_light_")
    assert "meshes/collision/" in urdf.read_text() and "meshes/visual/" not in urdf.read_text()
    (tmp_path / "file").write_text("")
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "file"))  # no cache directory can be made there
    elsewhere = light_urdf()
    assert elsewhere.name == urdf.name and elsewhere.read_text() == urdf.read_text()


def test_a_second_session_gets_round_0_from_the_cache_bit_for_bit(tmp_path):
    first = run(tmp_path / "a")
    assert trained0(first)["from_cache"] is False
    assert not any(e["from_cache"] for e in demo_events(first))
    second = run(tmp_path / "b")
    event = trained0(second)
    assert event["from_cache"] is True and event["cache_key"] == trained0(first)["cache_key"]
    assert event["epochs"] == trained0(first)["epochs"] and event["train_loss"] == trained0(first)["train_loss"]
    assert all(e["from_cache"] for e in demo_events(second))
    assert [e["seed"] for e in demo_events(second)] == [e["seed"] for e in demo_events(first)]
    assert_same_tensors(tensors(first), tensors(second))
    # The session holds its own copy, naming itself, not a link into the cache.
    path = second.checkpoint_path(0)
    assert path.stat().st_nlink == 1 and not path.is_symlink()
    from aia_engine.policy.checkpoint import load_checkpoint

    info = load_checkpoint(path).info
    assert info["session"] == "b" and info["pretraining_cache_key"] == event["cache_key"]
    assert load_checkpoint(path).training_seeds == load_checkpoint(first.checkpoint_path(0)).training_seeds
    # ... and so does round 0's evaluation: the same policy on the same scenes, copied too.
    evaluated = second.state().evaluated[0]
    assert evaluated["from_cache"] is True and first.state().evaluated[0]["from_cache"] is False
    assert evaluated["success_rate"] == first.state().evaluated[0]["success_rate"]
    assert second.eval_path(0).read_bytes() == first.eval_path(0).read_bytes()


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    """One session of the default settings and the cache it filled, made once for the cases
    below; each case works on its own copy of that cache."""
    root = tmp_path_factory.mktemp("base")
    previous = os.environ.get(ENV_VAR)
    os.environ[ENV_VAR] = str(root / "cache")
    try:
        return run(root / "a"), root / "cache"
    finally:
        if previous is None:
            del os.environ[ENV_VAR]
        else:
            os.environ[ENV_VAR] = previous


@pytest.mark.parametrize("change", [{"seed": 1}, {"updates": 3}, {"method_name": "aia"}])
def test_another_seed_setting_or_standardisation_misses(tmp_path, change, base_run, monkeypatch):
    base, cache = base_run
    shutil.copytree(cache, tmp_path / "cache")
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "cache"))
    other = run(tmp_path / "b", **change)
    assert trained0(other)["from_cache"] is False
    assert trained0(other)["cache_key"] != trained0(base)["cache_key"]
    assert other.state().evaluated[0]["from_cache"] is False
    # Demonstrations depend on the seed only: a new setting or method still reuses them.
    assert all(e["from_cache"] for e in demo_events(other)) == ("seed" not in change)


def test_methods_that_standardise_alike_share_round_0(tmp_path):
    run(tmp_path / "a", method_name="ceil")
    assert trained0(run(tmp_path / "b", method_name="bc"))["from_cache"] is True


def _entry_file(kind: str, key: str):
    directory = WorkCache(kind).directory
    record = json.loads((directory / f"{key}.json").read_text())
    return directory / record["file"]


def test_a_damaged_cache_entry_is_found_by_its_hash_and_replaced(tmp_path):
    first = run(tmp_path / "a")
    key = trained0(first)["cache_key"]
    content = _entry_file("pretraining", key)
    raw = bytearray(content.read_bytes())
    raw[-5] ^= 0x01  # a flipped bit in the weights
    content.write_bytes(bytes(raw))
    demo_key = demo_events(first)[0]["cache_key"]
    _entry_file("demonstrations", demo_key).write_bytes(b"not an episode")
    messages = []
    session = make_session(tmp_path / "b")
    from aia_engine.teach.loop import Progress

    run_session(session, teacher_for(session.spec), Progress(message=messages.append))
    assert trained0(session)["from_cache"] is False
    assert [e["from_cache"] for e in demo_events(session)] == [False, True]
    assert any("does not match the SHA-256" in m and "training again" in m for m in messages)
    assert any("does not match the SHA-256" in m and "recording it again" in m for m in messages)
    assert_same_tensors(tensors(first), tensors(session))  # retrained: the same weights again
    # The entry was put back whole: the next session reuses it.
    third = run(tmp_path / "c")
    assert trained0(third)["from_cache"] is True
    assert all(e["from_cache"] for e in demo_events(third))


def test_an_entry_that_hashes_right_but_is_no_checkpoint_is_retrained(tmp_path):
    """A matching hash is not trust: the content must still load as a safetensors checkpoint."""
    first = run(tmp_path / "a")
    key = trained0(first)["cache_key"]
    cache = WorkCache("pretraining")
    record = json.loads((cache.directory / f"{key}.json").read_text())
    assert cache.put(key, b"\x80\x04pickle?", "safetensors", record["meta"], record["determinants"])
    messages = []
    from aia_engine.teach.loop import Progress

    session = make_session(tmp_path / "b")
    run_session(session, teacher_for(session.spec), Progress(message=messages.append))
    assert trained0(session)["from_cache"] is False
    assert any("ignored the cached pre-training" in m for m in messages)
    assert_same_tensors(tensors(first), tensors(session))


def test_the_key_covers_what_round_0_depends_on(tmp_path):
    from aia_engine.data.episode import load_episode
    from aia_engine.policy.cache import pretraining_determinants
    from aia_engine.policy.config import TrainConfig

    session = run(tmp_path / "a")
    demos = [load_episode(session.demo_path(i)) for i in range(2)]
    config = TrainConfig(epochs=1, seed=0).as_dict()
    base = pretraining_determinants(demos, "push_button", method("ceil").pretraining, config, 2)
    key = digest(base)
    assert digest(pretraining_determinants(demos, "push_button", method("ceil").pretraining, config, 2)) == key
    changed = [
        pretraining_determinants(demos[:1], "push_button", method("ceil").pretraining, config, 2),
        pretraining_determinants(demos, "pick_and_lift", method("ceil").pretraining, config, 2),
        pretraining_determinants(demos, "push_button", method("aia").pretraining, config, 2),
        pretraining_determinants(demos, "push_button", method("ceil").pretraining, {**config, "threads": 1}, 2),
        pretraining_determinants(demos, "push_button", method("ceil").pretraining, {**config, "seed": 1}, 2),
    ]
    assert len({digest(d) for d in changed} | {key}) == len(changed) + 1
    demos[0].actions[3, 2] += 1e-6  # one action of one demonstration
    assert digest(pretraining_determinants(demos, "push_button", method("ceil").pretraining, config, 2)) != key
    assert {"aia", "torch", "numpy", "code"} <= set(base["versions"])


def test_two_writers_racing_on_one_key_leave_a_whole_entry(tmp_path):
    cache = WorkCache("pretraining", tmp_path)
    key = "0" * 32
    payloads = [bytes([i]) * 200_000 for i in range(8)]
    threads = [threading.Thread(target=cache.put, args=(key, p, "bin", {"i": i}, {}))
               for i, p in enumerate(payloads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    found = cache.get(key)
    assert found.problem is None and found.entry.data in payloads
    assert found.entry.meta["i"] == payloads.index(found.entry.data)
    assert not [p for p in os.listdir(cache.directory) if p.endswith(".tmp")]


def test_a_record_pointing_outside_its_entry_is_refused(tmp_path):
    cache = WorkCache("pretraining", tmp_path)
    key = "1" * 32
    assert cache.put(key, b"data", "bin", {}, {})
    record = json.loads((cache.directory / f"{key}.json").read_text())
    (tmp_path / "secret").write_bytes(b"data")
    record["file"] = "../secret"
    (cache.directory / f"{key}.json").write_text(json.dumps(record))
    assert cache.get(key).entry is None and "outside" in cache.get(key).problem
    (cache.directory / f"{key}.json").write_text("{not json")
    assert cache.get(key).entry is None and "damaged" in cache.get(key).problem
    assert cache.get("2" * 32).entry is None and cache.get("2" * 32).problem is None


def test_an_unwritable_cache_only_loses_the_reuse(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(ENV_VAR, str(blocker))  # a file where the cache directory should be
    session = run(tmp_path / "a")
    assert session.state().finished and trained0(session)["from_cache"] is False


def test_another_number_of_evaluation_episodes_evaluates_again(tmp_path):
    run(tmp_path / "a")
    spec = SessionSpec(task="push_button", method="ceil", teacher="typical", rounds=0, episodes_per_round=1,
                       initial_demos=2, seed=0, eval_episodes=2, eval_workers=1, pretrain_updates=2, finetune_epochs=1)
    session = create_session(spec, tmp_path / "b")
    run_session(session, teacher_for(spec))
    assert trained0(session)["from_cache"] is True  # the same round-0 policy ...
    evaluated = session.state().evaluated[0]  # ... evaluated on two episodes, not one
    assert evaluated["from_cache"] is False
    assert json.loads(session.eval_path(0).read_text())["episodes"] == 2


def test_a_damaged_cached_evaluation_is_evaluated_again(tmp_path):
    first = run(tmp_path / "a")
    key = first.state().evaluated[0]["cache_key"]
    _entry_file("evaluations", key).write_text('{"task": "push_button", "episodes": 1, "success_rate": 1.0}')
    messages = []
    from aia_engine.teach.loop import Progress

    session = make_session(tmp_path / "b")
    run_session(session, teacher_for(session.spec), Progress(message=messages.append))
    assert session.state().evaluated[0]["from_cache"] is False
    assert any("ignored the cached evaluation" in m and "SHA-256" in m for m in messages)
    assert session.eval_path(0).read_text() != ""
