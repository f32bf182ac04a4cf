"""The baselines as CEILing's code runs them, and AIA's data path: Eq. 1's counts, the dagger and
iwr weights, the loss's normalisation, round 0's standardisation. Tiny inputs, exact values."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from aia_engine.aia import CEILING_VARIANT, ceiling_steps
from aia_engine.data.labels import Feedback, Source
from aia_engine.policy.train import weighted_loss
from aia_engine.teach import loop
from aia_engine.teach.methods import method, methods, round0_method
from aia_engine.teach.processing import FeedbackCounts, alpha_for, build_training_set, pretraining_set
from conftest import make_episode

G, B, C, I = Feedback.GOOD, Feedback.BAD, Feedback.CORRECTION, Feedback.IDLE
A, H = Source.AGENT, Source.TEACHER

# A teaching episode of 20 steps: 5 agent steps left good, 2 marked bad, 12 corrections, 1 idle.
LABELS = [(A, G)] * 3 + [(A, B)] * 2 + [(H, C)] * 12 + [(H, I)] + [(A, G)] * 2


def teaching_episode():
    ep = make_episode(length=len(LABELS), seed=11, scene=False)
    return replace(
        ep,
        source=np.array([s for s, _ in LABELS], np.uint8),
        feedback=np.array([f for _, f in LABELS], np.uint8),
    )


def demos(n=2, length=6):
    return [make_episode(length=length, seed=s, scene=False) for s in range(n)]


# --- Eq. 1 counts as CEILing counts ----------------------------------------------------------


def test_eq1_counts_demonstration_steps_as_positive():
    # CEILing's dataset counts every step it adds, its 12 demonstration steps first:
    # alpha = (12 + 5 + 2) / 12.
    training = build_training_set(demos(), [teaching_episode()], method("ceil"))
    assert training.counts == FeedbackCounts(5, 2, 12)
    assert training.alpha == pytest.approx(19 / 12)
    # What the counts alone would give, without the demonstrations: (5 + 2) / 12.
    assert alpha_for(method("ceil"), training.counts, demo_steps=0) == pytest.approx(7 / 12)
    assert alpha_for(method("ceil"), FeedbackCounts(60, 20, 12), demo_steps=80) == pytest.approx(160 / 12)
    assert alpha_for(method("ceil"), FeedbackCounts(60, 20, 9), demo_steps=80) == 1.0  # N_cor < 10


def test_eq2_measures_corrections_against_the_agents_steps_only():
    # F_cor = 12 / 80 = 0.15 -> 1.2; counting the 80 demonstration steps would give 0.075 -> 1.5.
    assert alpha_for(method("aia"), FeedbackCounts(60, 20, 12), demo_steps=80) == 1.2
    assert alpha_for(method("aia-alpha-ceil"), FeedbackCounts(60, 20, 12), demo_steps=80) == pytest.approx(160 / 12)


# --- weights as CEILing's feedback types ------------------------------------------------------


@pytest.mark.parametrize(
    "name, agent_good, agent_bad",
    [("ceil", 1, 0), ("hg_dagger", 0, 0), ("iwr", 1, 1)],  # ceiling_full, dagger, iwr
)
def test_baseline_weights_are_ceilings(name, agent_good, agent_bad):
    alpha = 19 / 12
    training = build_training_set(demos(), [teaching_episode()], method(name))
    assert training.alpha == pytest.approx(alpha)
    recorded = {G: agent_good, B: agent_bad, C: alpha, I: 0}
    expected = np.array([recorded[f] for _, f in LABELS], np.float32)
    # Padded to 150 steps by repeating the last step, weight included (an agent step left good).
    index = ceiling_steps(len(LABELS), 150)
    np.testing.assert_allclose(training.weights[-1], expected[index], rtol=1e-6)
    assert training.episodes[-1].length == 150
    for demo, w in zip(training.episodes[:2], training.weights[:2]):
        assert demo.length == 150 and (w == 1).all()


def test_eva_trains_on_the_labels_only():
    training = build_training_set(demos(), [teaching_episode()], method("eva"))
    expected = np.array([{G: 1, B: 0, C: 0, I: 0}[f] for _, f in LABELS], np.float32)
    np.testing.assert_array_equal(training.weights[-1], expected[ceiling_steps(len(LABELS), 150)])


def test_baseline_trajectories_keep_their_recorded_values():
    ep = teaching_episode()
    training = build_training_set([], [ep], method("ceil"))
    out, index = training.episodes[0], ceiling_steps(ep.length, 150)
    for name in ("frames", "proprio", "actions", "source", "feedback", "stages"):
        np.testing.assert_array_equal(getattr(out, name), getattr(ep, name)[index], err_msg=name)


# --- AIA: all of its data standardised, round 0 included --------------------------------------


def test_round_0_trains_on_the_demonstrations_standardised_as_the_method_says(monkeypatch, tmp_path):
    from conftest import build_session

    session = loop.Session.open(build_session(tmp_path / "s"))
    captured = {}

    def fit_policy(episodes, config, weights=None, **kwargs):
        captured["episodes"], captured["weights"] = episodes, weights
        raise StopIteration

    monkeypatch.setattr(loop, "fit_policy", fit_policy)
    recorded = loop._load_demos(session)
    for name, variant in (("aia", "interp_linear_truncation"), ("ceil", CEILING_VARIANT), ("bc", CEILING_VARIANT)):
        with pytest.raises(StopIteration):
            loop._pretrain(session, method(name), loop.Progress(), loop.Resources(1, 1))
        assert [e.length for e in captured["episodes"]] == [150, 150], name
        assert all(len(w) == 150 and (w == 1).all() for w in captured["weights"]), name
        expected, _ = pretraining_set(recorded, method(name))
        for got, want in zip(captured["episodes"], expected):
            np.testing.assert_array_equal(got.actions, want.actions)
            np.testing.assert_array_equal(got.proprio, want.proprio)
    # Shorter than 150 steps, AIA's demonstrations are stretched (nearest steps), CEIL's padded.
    aia, _ = pretraining_set(recorded, method("aia"))
    ceil, _ = pretraining_set(recorded, method("ceil"))
    np.testing.assert_array_equal(ceil[0].proprio, recorded[0].proprio[ceiling_steps(recorded[0].length, 150)])
    assert not np.array_equal(aia[0].proprio, ceil[0].proprio)


def test_a_demonstration_longer_than_150_steps_is_standardised_for_aia_exactly_as_for_ceil():
    """Linear truncation takes round(i (T-1)/149), halves up; CEILing's subsample rounds the
    same times halves to even. A half needs 149 (prime) to divide T-1, and then every time is
    whole: the two never differ, so a task whose demonstrations all run longer than 150 steps
    (put_rubbish_in_bin, 214-257) gives AIA's round 0 exactly BC-20's data."""
    from aia_engine.aia.standardise import _nearest_steps

    assert all(np.array_equal(_nearest_steps(t, 150), ceiling_steps(t, 150)) for t in range(151, 1500))
    assert not any(np.array_equal(_nearest_steps(t, 150), ceiling_steps(t, 150)) for t in range(2, 150))
    for length in (151, 214, 257):
        recorded = [make_episode(length=length, seed=length, scene=False)]
        (aia,), _ = pretraining_set(recorded, method("aia"))
        (bc,), _ = pretraining_set(recorded, method("bc"))
        for name in ("frames", "proprio", "actions", "source", "feedback", "stages"):
            np.testing.assert_array_equal(getattr(aia, name), getattr(bc, name), err_msg=f"{name} at {length}")


def test_methods_say_how_they_standardise_and_which_round_0_they_share():
    table = methods()
    for name in ("bc", "eva", "iwr", "hg_dagger", "ceil"):
        assert table[name].standardise == CEILING_VARIANT and not table[name].rescale_deltas, name
        assert round0_method(name) == "bc"
    assert table["hg_dagger"].alpha == table["iwr"].alpha == "ceil"
    aia = table["aia"]
    assert (aia.standardise, aia.length, aia.rescale_deltas) == ("interp_linear_truncation", 150, False)
    assert (aia.delay_truncation, aia.alpha, aia.protocol) == (10, "correction_frequency", "reactive")
    rescaled = table["aia-std-rescaled"]
    assert rescaled.rescale_deltas and replace(rescaled, name="aia", description=aia.description, rescale_deltas=False) == aia
    for name in ("aia-trunc-3", "aia-alpha-ceil", "aia-proactive", "aia-sirius", "aia-std-interp-linear"):
        assert round0_method(name) == "aia", name
    for name in ("aia-std-end-linear", "aia-std-rescaled", "aia-len-demos"):
        assert round0_method(name) == name


def test_aia_std_rescaled_still_rescales():
    ep = replace(teaching_episode(), actions=np.tile(np.r_[np.full(7, 0.02), 1.0], (20, 1)).astype(np.float32))
    aia = build_training_set([], [ep], method("aia")).episodes[0]
    rescaled = build_training_set([], [ep], method("aia-std-rescaled")).episodes[0]
    np.testing.assert_array_equal(aia.actions[:, :7], np.float32(0.02))  # as recorded
    np.testing.assert_allclose(rescaled.actions[:, :7].sum(0), ep.actions[:, :7].sum(0), rtol=1e-5)
    np.testing.assert_allclose(rescaled.actions[:-1, :7], 0.02 * 19 / 149, rtol=1e-5)


# --- the loss, normalised as CEILing's ---------------------------------------------------------


def test_loss_is_the_mean_over_steps_so_weights_scale_it():
    pred = torch.zeros(1, 2, 2)
    target = torch.tensor([[[1.0, 1.0], [2.0, 2.0]]])  # per-step squared errors 1 and 4
    weights = torch.tensor([[2.0, 0.5]])
    assert weighted_loss(pred, target, weights).item() == pytest.approx(2.0)  # (2 + 2) / 2 steps
    assert weighted_loss(pred, target, 2 * weights).item() == pytest.approx(4.0)  # alpha scales it
    # Padding is not a step: 2 + 2 + 9 over 3 real steps (the weighted mean would be 13 / 3.5).
    pred = torch.zeros(2, 2, 2)
    target = torch.tensor([[[1.0, 1.0], [2.0, 2.0]], [[3.0, 3.0], [9.0, 9.0]]])
    weights = torch.tensor([[2.0, 0.5], [1.0, 0.0]])
    mask = torch.tensor([[True, True], [True, False]])
    assert weighted_loss(pred, target, weights, mask).item() == pytest.approx(13 / 3)
    assert weighted_loss(pred, target, torch.zeros(2, 2), mask).item() == 0.0
