"""A training stopped part-way goes on from its kept state bit for bit as if it had never
stopped; a state of another training, or a damaged one, is refused by name and changes nothing."""

import shutil

import pytest
import torch
from safetensors.torch import load_file

from aia_engine.data.doctor import examine
from aia_engine.data.journal import read_journal
from aia_engine.data.locations import cache_dir
from aia_engine.policy.checkpoint import CheckpointError
from aia_engine.policy.config import TrainConfig
from aia_engine.policy.dataset import SequenceDataset
from aia_engine.policy.network import ConvLSTMPolicy, PolicyConfig
from aia_engine.policy.resume import Resume
from aia_engine.policy.train import train
from aia_engine.teach.loop import Progress, run_session
from aia_engine.teach.simulated import teacher_for
from conftest import make_episode
from test_pretrain_cache import assert_same_tensors, make_session, trained0

SMALL = PolicyConfig(channels=(4, 8, 8), embedding=32, hidden=32)
CONFIG = TrainConfig(epochs=4, batch_size=2, threads=1, seed=3)


class Stop(Exception):
    pass


def data():
    episodes = [make_episode(8, seed=s, scene=False) for s in range(3)]
    train_set = SequenceDataset(episodes)
    val = SequenceDataset([make_episode(8, seed=9, scene=False)], proprio_norm=train_set.proprio_norm,
                          action_norm=train_set.action_norm)
    return train_set, val


def fresh(seed=0):
    torch.manual_seed(seed)
    return ConvLSTMPolicy(SMALL)


def stop_at(epoch):
    def progress(e, loss, val):
        if e == epoch:
            raise Stop
    return progress


def test_a_stopped_training_goes_on_bit_for_bit(tmp_path):
    train_set, val = data()
    straight = fresh()
    expected = train(straight, train_set, CONFIG, val)

    resume = Resume(tmp_path / "state.safetensors", "key", every_s=3600.0)  # kept only at the stop
    with pytest.raises(Stop):
        train(fresh(), train_set, CONFIG, val, stop_at(2), resume)
    assert resume.path.is_file()
    seen = []
    resumed = fresh(seed=1)  # other initial weights: the kept state replaces them
    report = train(resumed, train_set, CONFIG, val, lambda e, loss, v: seen.append((e, loss, v)), resume)

    assert_same_tensors(straight.state_dict(), resumed.state_dict())
    assert report.train_loss == expected.train_loss and report.val_loss == expected.val_loss
    assert report.epochs == 4 and report.frames == expected.frames
    assert [e for e, _, _ in seen] == [2, 3, 4]  # where it went on, then each new epoch
    assert seen[0][1:] == (expected.train_loss[1], expected.val_loss[1])


def test_the_state_kept_as_training_goes_resumes_as_well_as_one_kept_at_a_stop(tmp_path):
    """A kill leaves the last state kept on the way, not one written at a stop."""
    train_set, val = data()
    straight = fresh()
    train(straight, train_set, CONFIG, val)
    resume = Resume(tmp_path / "state.safetensors", "key", every_s=0.0)  # kept after every epoch
    kept = {}

    def copy_after_epoch_2(e, loss, v):
        if e == 2:
            kept["state"] = resume.path.read_bytes()

    train(fresh(), train_set, CONFIG, val, copy_after_epoch_2, resume)
    resume.path.write_bytes(kept["state"])  # as a process killed during epoch 3 would have left it
    seen = []
    resumed = fresh(seed=2)
    train(resumed, train_set, CONFIG, val, lambda e, loss, v: seen.append(e), resume)
    assert seen == [2, 3, 4]
    assert_same_tensors(straight.state_dict(), resumed.state_dict())


def test_a_state_of_another_training_or_a_damaged_one_is_refused_and_changes_nothing(tmp_path):
    train_set, val = data()
    resume = Resume(tmp_path / "state.safetensors", "key", every_s=3600.0)
    with pytest.raises(Stop):
        train(fresh(), train_set, CONFIG, val, stop_at(2), resume)
    kept = resume.path.read_bytes()

    policy = fresh(seed=5)
    before = {k: v.clone() for k, v in policy.state_dict().items()}
    with pytest.raises(CheckpointError, match="the state of another training"):
        train(policy, train_set, CONFIG, val, resume=Resume(resume.path, "other key"))
    assert_same_tensors(before, policy.state_dict())

    damaged = bytearray(kept)
    damaged[-100] ^= 0xFF  # a flipped bit in the tensors
    resume.path.write_bytes(bytes(damaged))
    with pytest.raises(CheckpointError, match="damaged training state"):
        train(policy, train_set, CONFIG, val, resume=resume)
    assert_same_tensors(before, policy.state_dict())

    resume.path.write_bytes(b"not a state")
    with pytest.raises(CheckpointError, match="not a training state written by aia"):
        train(policy, train_set, CONFIG, val, resume=resume)
    assert_same_tensors(before, policy.state_dict())


@pytest.fixture(scope="module")
def straight(module_cache_dir, tmp_path_factory):
    """The round-0 weights of a session whose 6-update pre-training (2 demonstrations: one
    update an epoch) ran through; its demonstrations stay in the module's cache."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("AIA_CACHE_DIR", str(module_cache_dir))
        session = make_session(tmp_path_factory.mktemp("straight") / "s", updates=6)
        run_session(session, teacher_for(session.spec))
    return load_file(session.checkpoint_path(0))


@pytest.fixture
def no_cached_pretraining(shared_work_cache):
    """The demonstrations from the module's cache, but round 0 trained, not taken from it."""
    shutil.rmtree(cache_dir() / "pretraining", ignore_errors=True)


def _stop(epoch, at):
    if epoch == at:
        raise Stop


def test_a_session_stopped_in_its_pre_training_resumes_it_bit_for_bit(straight, no_cached_pretraining, tmp_path):
    stopped = make_session(tmp_path / "b", updates=6)
    with pytest.raises(Stop):
        run_session(stopped, teacher_for(stopped.spec), Progress(train_epoch=lambda r, e, loss, val: _stop(e, 3)))
    assert stopped.training_state_path(0).is_file() and not stopped.checkpoint_path(0).exists()
    assert examine(stopped.path).healthy  # the doctor sees a state to go on from, not an orphan

    messages = []
    run_session(stopped, teacher_for(stopped.spec), Progress(message=messages.append))
    assert any("goes on from where it stopped" in m for m in messages)
    assert_same_tensors(straight, load_file(stopped.checkpoint_path(0)))
    assert not stopped.training_state_path(0).exists()  # gone once round 0 is journaled
    assert trained0(stopped)["from_cache"] is False and trained0(stopped)["epochs"] == 6
    events = [e["event"] for e in read_journal(stopped.path / "journal.jsonl").events]
    assert events.count("trained") == 1


def test_a_session_whose_kept_state_is_damaged_trains_from_the_start(straight, no_cached_pretraining, tmp_path):
    stopped = make_session(tmp_path / "b", updates=6)
    with pytest.raises(Stop):
        run_session(stopped, teacher_for(stopped.spec), Progress(train_epoch=lambda r, e, loss, val: _stop(e, 2)))
    stopped.training_state_path(0).write_bytes(b"\0" * 64)
    messages = []
    run_session(stopped, teacher_for(stopped.spec), Progress(message=messages.append))
    assert any("ignored the kept state of a stopped pre-training" in m and "training from the start" in m
               for m in messages)
    assert_same_tensors(straight, load_file(stopped.checkpoint_path(0)))
    assert not stopped.training_state_path(0).exists()


def test_a_stop_whose_state_cannot_be_written_still_stops_for_its_own_reason(tmp_path, monkeypatch):
    from aia_engine.data.atomic import DiskFullError
    from aia_engine.policy import train as training

    def disk_full(resume, *args):
        raise DiskFullError(resume.path)

    monkeypatch.setattr(training, "save_state", disk_full)
    train_set, val = data()
    with pytest.raises(Stop):  # not the disk-full error of the state's write
        train(fresh(), train_set, CONFIG, val, stop_at(2), Resume(tmp_path / "state.safetensors", "key", 3600.0))
    assert not (tmp_path / "state.safetensors").exists()
