"""The policy: it learns, weights mean what they say, checkpoints round-trip and refuse junk."""

import pickle

import numpy as np
import pytest
import torch

from aia_engine.policy.actor import PolicyActor
from aia_engine.policy.checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint
from aia_engine.policy.config import TrainConfig
from aia_engine.policy.dataset import SequenceDataset
from aia_engine.policy.network import ConvLSTMPolicy, PolicyConfig
from aia_engine.policy.train import evaluate_loss, forward_batch, random_shift, train, weighted_loss
from aia_engine.tasks.env import Observation
from conftest import make_episode

SMALL = PolicyConfig(channels=(4, 8, 8), embedding=32, hidden=32)


def tiny_dataset(n=3, length=12):
    return SequenceDataset([make_episode(length=length, seed=s, scene=False) for s in range(n)])


def test_overfits_a_tiny_dataset():
    torch.manual_seed(0)
    data = tiny_dataset()
    policy = ConvLSTMPolicy(SMALL)
    before = evaluate_loss(policy, data)
    train(policy, data, TrainConfig(epochs=150, batch_size=3, lr=3e-3, threads=1))
    after = evaluate_loss(policy, data)
    assert after < before / 10, (before, after)


def test_random_shift_moves_each_sequence_by_one_offset_with_its_edges_repeated():
    images = torch.randint(0, 256, (6, 2, 3, 5, 7), dtype=torch.uint8, generator=torch.Generator().manual_seed(1))
    draws = torch.randint(-3, 4, (6, 2), generator=torch.Generator().manual_seed(7))
    shifted = random_shift(images, 3, torch.Generator().manual_seed(7))
    for i, (dy, dx) in enumerate(draws.tolist()):  # the definition, one pixel at a time
        for y in range(5):
            for x in range(7):
                source = images[i, :, :, min(max(y + dy, 0), 4), min(max(x + dx, 0), 6)]
                assert torch.equal(shifted[i, :, :, y, x], source), (i, dy, dx, y, x)
    assert torch.equal(random_shift(images, 0, torch.Generator()), images)
    with pytest.raises(ValueError, match="does not fit a 5x7 frame"):
        random_shift(images, 5, torch.Generator())


def test_a_batch_holds_each_sequences_frames_channels_last_with_its_last_frame_repeated():
    episodes = [make_episode(length=n, seed=s, scene=False) for s, n in ((1, 4), (2, 7), (3, 5))]
    batch = SequenceDataset(episodes).batch([2, 0, 1])
    assert batch.images.shape == (3, 7, 3, 128, 128)
    assert batch.images.permute(0, 1, 3, 4, 2).is_contiguous()  # (B, T, H, W, 3) in memory
    for row, episode in enumerate(episodes[i] for i in (2, 0, 1)):
        for t in range(7):
            expected = torch.from_numpy(episode.frames[min(t, episode.length - 1)]).permute(2, 0, 1)
            assert torch.equal(batch.images[row, t], expected), (row, t)
        assert batch.mask[row].tolist() == [t < episode.length for t in range(7)]


def test_the_frames_memory_layout_changes_no_shifted_frame_and_no_prediction():
    torch.manual_seed(0)
    batch = SequenceDataset([make_episode(length=n, seed=n, scene=False) for n in (6, 9)]).batch([0, 1])
    nchw = batch.images.contiguous()
    assert not torch.equal(torch.tensor(nchw.stride()), torch.tensor(batch.images.stride()))
    shifted = random_shift(batch.images, 4, torch.Generator().manual_seed(3))
    assert torch.equal(shifted, random_shift(nchw, 4, torch.Generator().manual_seed(3)))
    policy = ConvLSTMPolicy(SMALL)
    with torch.no_grad():
        channels_last = forward_batch(policy, batch)
        batch.images = nchw
        assert torch.equal(forward_batch(policy, batch), channels_last)


def test_zero_weight_removes_a_steps_influence():
    torch.manual_seed(0)
    data = tiny_dataset(n=1)
    policy = ConvLSTMPolicy(SMALL)
    batch = data.batch([0])
    weights = batch.weights.clone()
    weights[0, 5] = 0.0

    def grads(targets):
        policy.zero_grad()
        weighted_loss(forward_batch(policy, batch), targets, weights).backward()
        return [p.grad.clone() for p in policy.parameters()]

    changed = batch.actions.clone()
    changed[0, 5] += 100.0  # a wildly different target on the zero-weight step ...
    for a, b in zip(grads(batch.actions), grads(changed)):
        torch.testing.assert_close(a, b, rtol=0, atol=0)  # ... changes no gradient
    changed[0, 6] += 100.0  # while a weighted step does
    assert any(not torch.equal(a, b) for a, b in zip(grads(batch.actions), grads(changed)))


def test_padding_does_not_change_the_loss():
    torch.manual_seed(0)
    short, long = make_episode(length=5, seed=1, scene=False), make_episode(length=11, seed=2, scene=False)
    policy = ConvLSTMPolicy(SMALL)
    alone = SequenceDataset([short])
    together = SequenceDataset([short, long], proprio_norm=alone.proprio_norm, action_norm=alone.action_norm)
    with torch.no_grad():
        a = forward_batch(policy, alone.batch([0]))
        b = forward_batch(policy, together.batch([0, 1]))
    torch.testing.assert_close(a[0], b[0, :5], rtol=1e-5, atol=1e-6)


def checkpoint_of(policy, data):
    return Checkpoint(policy, data.proprio_norm, data.action_norm, {"task": "pick_and_lift", "training_seeds": [1, 2]})


def test_checkpoint_round_trip_gives_identical_actions(tmp_path):
    torch.manual_seed(0)
    data = tiny_dataset(n=1)
    ck = checkpoint_of(ConvLSTMPolicy(SMALL), data)
    save_checkpoint(ck, tmp_path / "p.safetensors")
    loaded = load_checkpoint(tmp_path / "p.safetensors")
    assert loaded.info["training_seeds"] == [1, 2] and loaded.training_seeds == {1, 2}
    ep = make_episode(length=8, seed=3, scene=False)
    a, b = PolicyActor(ck), PolicyActor(loaded)
    for t in range(ep.length):
        obs = Observation(ep.frames[t], ep.proprio[t])
        np.testing.assert_array_equal(a.act(obs), b.act(obs))


def test_actor_carries_recurrent_state():
    torch.manual_seed(0)
    data = tiny_dataset(n=1)
    actor = PolicyActor(checkpoint_of(ConvLSTMPolicy(SMALL), data))
    ep = make_episode(length=3, seed=4, scene=False)
    first = [actor.act(Observation(ep.frames[t], ep.proprio[t])) for t in range(3)]
    actor.reset()
    again = actor.act(Observation(ep.frames[0], ep.proprio[0]))
    np.testing.assert_array_equal(first[0], again)
    # Stepwise acting equals running the whole sequence at once.
    ck = actor.checkpoint
    images = torch.from_numpy(ep.frames[:3]).permute(0, 3, 1, 2)[None]
    proprio = torch.from_numpy(ck.proprio_norm.apply(ep.proprio[:3]))[None]
    with torch.no_grad():
        whole, _ = ck.policy(images, proprio)
    expected = ck.action_norm.invert(whole[0].numpy())
    np.testing.assert_allclose(np.stack(first)[:, :7], expected[:, :7], rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("content", [b"", b"hello world", b"\x00" * 64])
def test_junk_is_not_a_checkpoint(tmp_path, content):
    path = tmp_path / "junk.safetensors"
    path.write_bytes(content)
    with pytest.raises(CheckpointError, match="junk.safetensors: not an aia checkpoint"):
        load_checkpoint(path)


def test_pickle_offered_as_checkpoint_is_refused_and_never_runs(tmp_path):
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    path = tmp_path / "evil.safetensors"
    path.write_bytes(pickle.dumps({"state_dict": Payload()}))
    with pytest.raises(CheckpointError, match="not an aia checkpoint"):
        load_checkpoint(path)
    torch_file = tmp_path / "evil.pt"
    torch.save({"x": torch.zeros(2)}, torch_file)
    with pytest.raises(CheckpointError):
        load_checkpoint(torch_file)
    assert not marker.exists()


def test_missing_checkpoint(tmp_path):
    with pytest.raises(CheckpointError, match="no such checkpoint file"):
        load_checkpoint(tmp_path / "nope.safetensors")
