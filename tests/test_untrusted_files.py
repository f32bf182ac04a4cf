"""No code from files: a crafted pickle offered as a checkpoint or an episode is refused with a
clear message and never runs, wherever it is offered; and the sources hold no unpickling."""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from aia_engine.cli import main
from aia_engine.data.doctor import QUARANTINE, examine
from aia_engine.data.episode import EpisodeFileError, load_episode, save_episode
from aia_engine.policy.checkpoint import CheckpointError, load_checkpoint
from conftest import build_session, make_episode

ROOT = Path(__file__).resolve().parents[1]


class Payload:
    """Unpickling this creates the marker file: proof that code from the file ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def torch_pickle(path: Path, marker: Path) -> Path:
    torch.save({"weights": Payload(marker)}, path)  # a zip archive holding data.pkl
    return path


def raw_pickle(path: Path, marker: Path) -> Path:
    path.write_bytes(pickle.dumps(Payload(marker)))
    return path


def npy_pickle(path: Path, marker: Path) -> Path:
    with open(path, "wb") as f:
        np.save(f, np.array([Payload(marker)], dtype=object), allow_pickle=True)
    return path


def npz_pickle(path: Path, marker: Path) -> Path:
    """A sound episode file but for its actions: an object array, which only unpickling reads."""
    save_episode(make_episode(), path)
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["actions"] = np.array([Payload(marker)], dtype=object)
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    return path


CRAFTED = {"torch.save": torch_pickle, "pickle": raw_pickle, "np.save object array": npy_pickle,
           "npz with an object array": npz_pickle}


@pytest.fixture
def marker(tmp_path) -> Path:
    marker = tmp_path / "code-from-the-file-ran"
    yield marker
    assert not marker.exists(), "unpickling ran code from a file"


@pytest.mark.parametrize("craft", CRAFTED)
@pytest.mark.parametrize("name", ["model.safetensors", "model.pt", "model.npz"])
def test_a_pickle_offered_as_a_checkpoint_is_refused(tmp_path, marker, craft, name):
    path = CRAFTED[craft](tmp_path / name, marker)
    with pytest.raises(CheckpointError, match=re.escape(f"{path}: not an aia checkpoint")):
        load_checkpoint(path)


@pytest.mark.parametrize("craft", CRAFTED)
def test_a_pickle_offered_as_an_episode_is_refused(tmp_path, marker, craft):
    path = CRAFTED[craft](tmp_path / "episode_00000.npz", marker)
    with pytest.raises(EpisodeFileError, match=re.escape(f"{path}: damaged or not an episode file")):
        load_episode(path)


def test_aia_eval_and_train_refuse_pickles(tmp_path, marker, capsys):
    checkpoint = torch_pickle(tmp_path / "model.pt", marker)
    assert main(["eval", str(checkpoint), "--task", "push_button", "--episodes", "1"]) == 1
    assert f"{checkpoint}: not an aia checkpoint" in " ".join(capsys.readouterr().err.split())
    episodes = tmp_path / "episodes"
    episodes.mkdir()
    npy_pickle(episodes / "episode_00000.npz", marker)
    assert main(["train", str(episodes), "--out", str(tmp_path / "out.safetensors")]) == 1
    assert "episode_00000.npz: damaged or not an episode file" in " ".join(capsys.readouterr().err.split())
    assert not (tmp_path / "out.safetensors").exists()


def test_aia_doctor_reports_pickles_in_a_session_and_quarantines_them(tmp_path, marker, capsys):
    session = build_session(tmp_path / "s")
    torch_pickle(session / "checkpoints" / "round_01.safetensors", marker)
    npz_pickle(session / "episodes" / "r01_e00000.npz", marker)
    assert main(["doctor", str(session)]) == 1
    out = " ".join(capsys.readouterr().out.split())
    assert "episodes/r01_e00000.npz: damaged or not an episode file" in out
    assert "checkpoints/round_01.safetensors: not an aia checkpoint" in out
    assert main(["doctor", str(session), "--repair"]) == 0
    moved = {p.name for p in (session / QUARANTINE).rglob("*") if p.is_file()}
    assert {"r01_e00000.npz", "round_01.safetensors"} <= moved and examine(session).healthy


# Ways to run code from a file's bytes. (Multiprocessing pickles its own messages between the
# evaluation workers; that never reads a file, and no source imports pickle for it.)
FORBIDDEN = {
    "a pickle import": re.compile(r"^\s*(import|from)\s+(c?pickle|dill|cloudpickle|joblib|shelve|marshal)\b"),
    "allow_pickle=True": re.compile(r"allow_pickle\s*=\s*True"),
    "np.load without allow_pickle=False": re.compile(r"\bn(p|umpy)\.load\((?![^)]*allow_pickle\s*=\s*False)"),
    "torch.load without weights_only=True": re.compile(r"\btorch\.load\((?![^)]*weights_only\s*=\s*True)"),
    "yaml.load": re.compile(r"\byaml\.(unsafe_)?load\("),
    "eval or exec of text": re.compile(r"(?<![.\w])(eval|exec)\("),
}


def test_the_sources_never_unpickle_or_evaluate_file_contents():
    sources = sorted((ROOT / "aia_engine").rglob("*.py")) + sorted((ROOT / "aia_tui").rglob("*.py"))
    assert len(sources) > 40
    found = [f"{path.relative_to(ROOT)}:{n}: {what}: {line.strip()}"
             for path in sources
             for n, line in enumerate(path.read_text().splitlines(), start=1)
             for what, pattern in FORBIDDEN.items() if pattern.search(line)]
    assert found == []
