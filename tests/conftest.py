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


@pytest.fixture(autouse=True)
def private_config(tmp_path_factory, monkeypatch):
    """Tests never read or write the user's own settings (remembered theme and the like)."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path_factory.mktemp("config")))


@pytest.fixture
def episode() -> Episode:
    return make_episode()
