import numpy as np
import pytest

from aia_engine.data.episode import Episode
from aia_engine.data.labels import Feedback, Source


def make_episode(length: int = 6, stages: int = 3, scene: bool = True, seed: int = 7) -> Episode:
    """A small synthetic episode with distinct, checkable values."""
    rng = np.random.default_rng(seed)
    reached = np.zeros((length, stages), bool)
    for t in range(length):
        reached[t, : min(stages, t // 2)] = True
    return Episode(
        task="pick_and_lift",
        seed=seed,
        frames=rng.integers(0, 256, (length, 128, 128, 3), dtype=np.uint8),
        scene_frames=rng.integers(0, 256, (length, 36, 48, 3), dtype=np.uint8) if scene else None,
        proprio=rng.normal(size=(length, 8)).astype(np.float32),
        actions=rng.normal(size=(length, 8)).astype(np.float32),
        source=np.array([Source.DEMO] * length, np.uint8),
        feedback=np.array([Feedback.GOOD] * length, np.uint8),
        stages=reached,
        stage_names=tuple(f"stage {i}" for i in range(stages)),
        success=True,
        info={"note": "synthetic"},
    )


@pytest.fixture(scope="module", autouse=True)
def private_module_config(tmp_path_factory):
    """Module-scoped fixtures are set up before the function-scoped ``private_config`` below, so
    they would read and fill the user's own cache (and a later run would find its entries there):
    each module gets a config and a cache of its own first."""
    patch = pytest.MonkeyPatch()
    patch.setenv("XDG_CONFIG_HOME", str(tmp_path_factory.mktemp("module-config")))
    patch.setenv("AIA_CACHE_DIR", str(tmp_path_factory.mktemp("module-own-cache")))
    yield
    patch.undo()


@pytest.fixture(autouse=True)
def private_config(tmp_path_factory, monkeypatch):
    """Tests never read or write the user's own settings (remembered theme and the like) or cache."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path_factory.mktemp("config")))
    monkeypatch.setenv("AIA_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))  # no reuse between tests


@pytest.fixture(scope="module")
def module_cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("module-cache")


@pytest.fixture
def shared_work_cache(private_config, module_cache_dir, monkeypatch):
    """One work cache for a module's tests, for modules whose tests all start the same session
    and test what comes after round 0 (a protocol, a connection): the first computes round 0,
    the others take it from the cache, bit for bit (tests/test_pretrain_cache.py shows it is)."""
    monkeypatch.setenv("AIA_CACHE_DIR", str(module_cache_dir))


@pytest.fixture
def episode() -> Episode:
    return make_episode()


def build_session(path, name: str = ""):
    """A finished one-round push_button session (ceil, two demonstrations, two episodes) laid out
    and journaled as the loop writes one, from synthetic episodes and small untrained checkpoints:
    no simulator. ``aia resume`` carries it on for real once a repair has dropped some of it."""
    import json

    from aia_engine.data.episode import save_episode
    from aia_engine.data.session import Session, SessionSpec
    from aia_engine.policy.checkpoint import Checkpoint, save_checkpoint
    from aia_engine.policy.network import ConvLSTMPolicy, PolicyConfig
    from aia_engine.policy.normalise import Normaliser
    from aia_engine.teach.methods import method
    from aia_engine.teach.simulated import profile

    spec = SessionSpec(task="push_button", method="ceil", rounds=1, episodes_per_round=2, initial_demos=2,
                       eval_episodes=1, eval_workers=1, pretrain_updates=2, finetune_epochs=1, name=name)
    session = Session.create(path, spec, method("ceil").as_dict(), profile("typical").as_dict())
    journal = session.journal
    for i in range(2):
        demo = make_episode(seed=i, scene=False)
        save_episode(demo, session.demo_path(i))
        journal.append("demo_saved", index=i, file=f"episodes/demo_{i:05d}.npz", seed=i, length=demo.length)
    norm = Normaliser(np.zeros(8, np.float32), np.ones(8, np.float32))
    small = PolicyConfig(channels=(4, 8, 8), embedding=32, hidden=32)
    for r in range(2):
        if r:
            for k in range(2):
                episode = make_episode(seed=100 + k, scene=False)
                save_episode(episode, session.episode_path(r, k))
                journal.append("episode_saved", round=r, index=k, file=f"episodes/r{r:02d}_e{k:05d}.npz",
                               seed=100 + k, success=True, length=episode.length, stages=[1, 1, 1],
                               interventions=0, n_pos=6, n_neg=0, n_cor=0, f_cor=0.0)
        save_checkpoint(Checkpoint(ConvLSTMPolicy(small), norm, norm, {"task": "push_button"}),
                        session.checkpoint_path(r))
        journal.append("trained", round=r, checkpoint=f"checkpoints/round_{r:02d}.safetensors", seconds=0.1,
                       epochs=1, train_loss=0.5, val_loss=None)
        record = {"task": "push_button", "episodes": 1, "success_rate": 0.0, "interval95": [0.0, 0.79],
                  "stage_names": ["a", "b", "c"], "stage_rates": [1.0, 0.0, 0.0], "mean_length": 150.0,
                  "seconds": 1.0}
        session.eval_path(r).write_text(json.dumps(record))
        summary = {k: record[k] for k in ("success_rate", "interval95", "stage_rates", "mean_length", "seconds")}
        journal.append("evaluated", round=r, file=f"evals/round_{r:02d}.json", **summary)
    journal.append("finished")
    return path
