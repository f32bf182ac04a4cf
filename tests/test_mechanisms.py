"""AIA mechanisms (aia_engine.aia) on tiny synthetic arrays with exact expected outputs."""

import math

import numpy as np
import pytest

from aia_engine.aia import (
    ALL_VARIANTS,
    CEILING_VARIANT,
    VARIANTS,
    alpha_ceil,
    alpha_constant,
    alpha_correction_frequency,
    ceiling_steps,
    compensate_delay,
    correction_frequency,
    correction_segments,
    feedback_counts,
    sirius_downweight,
    standardise,
    step_weights,
)
from aia_engine.data.labels import Feedback, Source
from conftest import make_episode

G, B, C, I = Feedback.GOOD, Feedback.BAD, Feedback.CORRECTION, Feedback.IDLE
D, A, H = Source.DEMO, Source.AGENT, Source.TEACHER
END, INTERP, MIRROR, DIRECT, UNIFORM = VARIANTS
CEILING = CEILING_VARIANT


# --- trajectory standardisation ---------------------------------------------------------------


def trajectory(joint0, gripper, feedback=None):
    """Per-step arrays whose values name their step: proprio[:, 0] = 10 t, frames filled with t."""
    steps = len(joint0)
    actions = np.zeros((steps, 8), np.float32)
    actions[:, 0], actions[:, 1], actions[:, 7] = joint0, -np.asarray(joint0), gripper
    proprio = np.zeros((steps, 8), np.float32)
    proprio[:, 0] = 10 * np.arange(steps)
    proprio[:, 7] = 0.5
    arrays = {
        "frames": np.repeat(np.arange(steps, dtype=np.uint8), 2 * 2 * 3).reshape(steps, 2, 2, 3),
        "proprio": proprio,
        "actions": actions,
        "source": np.arange(steps, dtype=np.uint8) % 3,
        "weights": np.arange(steps, dtype=np.float32) / 10,
    }
    if feedback is not None:
        arrays["feedback"] = np.array(feedback, np.uint8)
    return arrays


SHORT = trajectory([1, 2, 3, 4], [1, -1, -1, 1], feedback=[G, B, C, I])
LONG = trajectory(np.arange(1, 11), [1, 1, 1, -1, -1, -1, -1, 1, 1, 1])

# variant -> (index, joint-0 deltas, gripper, proprio[:, 0]). Joint deltas as recorded at the
# nearest source step (the default, AIA's, CEILing's convention).
SHORT_TO_7 = {
    END: (
        [0, 1, 2, 3, 3, 3, 3], [1, 2, 3, 4, 0, 0, 0], [1, -1, -1, 1, 1, 1, 1],
        [0, 10, 20, 30, 30, 30, 30],
    ),
    # sampled at 0, 0.5, 1, ..., 3 (nearest steps 0 1 1 2 2 3 3); proprio as recorded there
    INTERP: (
        [0, 1, 1, 2, 2, 3, 3], [1, 2, 2, 3, 3, 4, 4], [1, -1, -1, -1, -1, 1, 1],
        [0, 10, 10, 20, 20, 30, 30],
    ),
    # walk 0 1 2 3 2 1 0 1 2 3 (10 steps), sampled at 0, 1.5, 3, ..., 9
    MIRROR: (
        [0, 2, 3, 1, 0, 2, 3], [1, 3, 4, 2, 1, 3, 4], [1, -1, 1, -1, 1, -1, 1],
        [0, 20, 30, 10, 0, 20, 30],
    ),
    # CEILing pads with the last step, everything as recorded, proprio included
    CEILING: (
        [0, 1, 2, 3, 3, 3, 3], [1, 2, 3, 4, 4, 4, 4], [1, -1, -1, 1, 1, 1, 1],
        [0, 10, 20, 30, 30, 30, 30],
    ),
}
SHORT_TO_7[DIRECT] = SHORT_TO_7[UNIFORM] = SHORT_TO_7[INTERP]

LONG_TO_6 = {
    # sampled at 0, 1.8, 3.6, 5.4, 7.2, 9 (nearest steps 0 2 4 5 7 9)
    INTERP: (
        [0, 2, 4, 5, 7, 9], [1, 3, 5, 6, 8, 10], [1, 1, -1, -1, 1, 1], [0, 20, 40, 50, 70, 90],
    ),
    DIRECT: (
        [0, 1, 2, 3, 4, 9], [1, 2, 3, 4, 5, 10], [1, 1, 1, -1, -1, 1], [0, 10, 20, 30, 40, 90],
    ),
    UNIFORM: (
        [0, 2, 4, 5, 7, 9], [1, 3, 5, 6, 8, 10], [1, 1, -1, -1, 1, 1], [0, 20, 40, 50, 70, 90],
    ),
    # round(linspace(0, 9, 6)) = round(0, 1.8, 3.6, 5.4, 7.2, 9)
    CEILING: (
        [0, 2, 4, 5, 7, 9], [1, 3, 5, 6, 8, 10], [1, 1, -1, -1, 1, 1], [0, 20, 40, 50, 70, 90],
    ),
}
LONG_TO_6[END] = LONG_TO_6[MIRROR] = LONG_TO_6[INTERP]

# The ablation aia-std-rescaled: joint deltas rescaled to keep the total displacement.
SHORT_TO_7_RESCALED = {
    END: SHORT_TO_7[END],
    # commanded joint 0 at 0, 0.5, 1, ..., 3: 0, 0.5, 1, 2, 3, 4.5, 6
    INTERP: (
        [0, 1, 1, 2, 2, 3, 3], [.5, .5, 1, 1, 1.5, 1.5, 4], [1, -1, -1, -1, -1, 1, 1],
        [0, 5, 10, 15, 20, 25, 30],
    ),
    # a reflected stretch moves back: its deltas are negated
    MIRROR: (
        [0, 2, 3, 1, 0, 2, 3], [2, 4, -4, -2, 2, 4, 4], [1, -1, 1, -1, 1, -1, 1],
        [0, 15, 30, 15, 0, 15, 30],
    ),
}
SHORT_TO_7_RESCALED[DIRECT] = SHORT_TO_7_RESCALED[UNIFORM] = SHORT_TO_7_RESCALED[INTERP]

LONG_TO_6_RESCALED = {
    # commanded joint 0 at 0, 1.8, 3.6, 5.4, 7.2, 9: 0, 2.6, 8.4, 17.4, 29.6, 45
    INTERP: (
        [0, 2, 4, 5, 7, 9], [2.6, 5.8, 9, 12.2, 15.4, 10], [1, 1, -1, -1, 1, 1],
        [0, 18, 36, 54, 72, 90],
    ),
    DIRECT: LONG_TO_6[DIRECT],
    UNIFORM: (
        [0, 2, 4, 5, 7, 9], [3, 7, 5, 13, 17, 10], [1, 1, -1, -1, 1, 1], [0, 20, 40, 50, 70, 90],
    ),
}
LONG_TO_6_RESCALED[END] = LONG_TO_6_RESCALED[MIRROR] = LONG_TO_6_RESCALED[INTERP]

AS_RECORDED = [(v, False) for v in ALL_VARIANTS]
RESCALED = [(v, True) for v in VARIANTS]


def check(result, source, expected):
    index, joint0, gripper, proprio0 = expected
    out = result.arrays
    np.testing.assert_array_equal(result.index, index)
    np.testing.assert_allclose(out["actions"][:, 0], joint0, rtol=0, atol=1e-5)
    np.testing.assert_allclose(out["actions"][:, 1], -np.asarray(joint0, float), rtol=0, atol=1e-5)
    np.testing.assert_array_equal(out["actions"][:, 2:7], 0)
    np.testing.assert_array_equal(out["actions"][:, 7], gripper)
    np.testing.assert_allclose(out["proprio"][:, 0], proprio0, rtol=0, atol=1e-4)
    np.testing.assert_array_equal(out["proprio"][:, 7], 0.5)
    for name in ("frames", "source", "feedback", "weights"):
        if name in source:
            np.testing.assert_array_equal(out[name], source[name][index], err_msg=name)
    for name, value in source.items():
        assert out[name].dtype == value.dtype, name


@pytest.mark.parametrize("variant, rescale", AS_RECORDED + RESCALED)
def test_short_trajectory_is_extended(variant, rescale):
    result = standardise(SHORT, length=7, variant=variant, rescale_deltas=rescale)
    check(result, SHORT, (SHORT_TO_7_RESCALED if rescale else SHORT_TO_7)[variant])


@pytest.mark.parametrize("variant, rescale", AS_RECORDED + RESCALED)
def test_long_trajectory_is_truncated(variant, rescale):
    result = standardise(LONG, length=6, variant=variant, rescale_deltas=rescale)
    check(result, LONG, (LONG_TO_6_RESCALED if rescale else LONG_TO_6)[variant])


def test_labels_are_taken_from_the_nearest_step_never_blended():
    out = standardise(SHORT, length=7, variant=INTERP).arrays
    np.testing.assert_array_equal(out["feedback"], [G, B, B, C, C, I, I])
    np.testing.assert_array_equal(out["frames"][:, 0, 0, 0], [0, 1, 1, 2, 2, 3, 3])


def random_trajectory(steps, seed):
    rng = np.random.default_rng(seed)
    return {
        "proprio": rng.normal(size=(steps, 8)).astype(np.float32),
        "actions": np.c_[
            rng.normal(0, 0.05, (steps, 7)), rng.choice([-1.0, 1.0], steps)
        ].astype(np.float32),
        "weights": rng.random(steps).astype(np.float32),
    }


@pytest.mark.parametrize("variant", ALL_VARIANTS)
@pytest.mark.parametrize("steps, length", [(1, 4), (2, 5), (3, 150), (149, 150), (151, 150), (400, 150)])
def test_actions_are_the_nearest_recorded_steps(variant, steps, length):
    """Every output step's action is the one recorded at its source step (CEILing's
    convention), except end extension's appended hold steps, which hold still (mirror
    extension end-extends a single step: it has nothing to reflect)."""
    arrays = random_trajectory(steps, steps)
    result = standardise(arrays, length=length, variant=variant)
    expected = arrays["actions"][result.index].copy()
    if (variant == END or (variant == MIRROR and steps == 1)) and steps < length:
        expected[steps:, :7] = 0
    np.testing.assert_array_equal(result.arrays["actions"], expected)
    np.testing.assert_array_equal(result.arrays["weights"], arrays["weights"][result.index])


def downsample_traj(traj, target_len):
    """CEILing's src/utils.py, verbatim: the reference for its padding and subsampling."""
    if len(traj) == target_len:
        return traj
    elif len(traj) < target_len:
        return traj + [traj[-1]] * (target_len - len(traj))
    else:
        indeces = np.linspace(start=0, stop=len(traj) - 1, num=target_len)
        indeces = np.round(indeces).astype(int)
        return np.array([traj[i] for i in indeces])


def test_ceiling_rounds_halves_to_even_as_its_code_does():
    # linspace(0, 3, 3) = 0, 1.5, 3 and linspace(0, 5, 3) = 0, 2.5, 5: numpy rounds halves to even
    np.testing.assert_array_equal(ceiling_steps(4, 3), [0, 2, 3])
    np.testing.assert_array_equal(ceiling_steps(6, 3), [0, 2, 5])
    np.testing.assert_array_equal(standardise(random_trajectory(6, 0), 3, INTERP).index, [0, 3, 5])
    np.testing.assert_array_equal(ceiling_steps(2, 5), [0, 1, 1, 1, 1])
    six = trajectory([1, 2, 3, 4, 5, 6], [1, 1, -1, -1, 1, 1])
    out = standardise(six, length=3, variant=CEILING).arrays
    np.testing.assert_array_equal(out["actions"][:, 0], [1, 3, 6])
    np.testing.assert_array_equal(out["proprio"][:, 0], [0, 20, 50])  # as recorded, not interpolated


@pytest.mark.parametrize("steps", [1, 2, 3, 7, 149, 150, 151, 152, 299, 300, 450])
def test_ceiling_matches_its_reference_code(steps):
    arrays = {**random_trajectory(steps, steps), "feedback": np.arange(steps, dtype=np.uint8) % 4}
    result = standardise(arrays, length=150, variant=CEILING)
    for name, value in arrays.items():
        reference = np.array(downsample_traj(list(value), 150))
        np.testing.assert_array_equal(result.arrays[name], reference, err_msg=name)


@pytest.mark.parametrize("variant, rescale", AS_RECORDED + RESCALED)
@pytest.mark.parametrize("source", [SHORT, LONG], ids=["short", "long"])
def test_terminal_step_is_preserved(variant, rescale, source):
    result = standardise(source, length=7 if source is SHORT else 6, variant=variant, rescale_deltas=rescale)
    out = result.arrays
    assert result.index[-1] == len(source["actions"]) - 1
    for name in ("frames", "proprio", "source", "weights"):
        np.testing.assert_array_equal(out[name][-1], source[name][-1], err_msg=name)
    if variant == END and source is SHORT:
        np.testing.assert_array_equal(out["actions"][-1], [0, 0, 0, 0, 0, 0, 0, 1])  # holding
    else:
        np.testing.assert_array_equal(out["actions"][-1], source["actions"][-1])


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize(
    "steps, length", [(1, 4), (2, 5), (3, 150), (9, 9), (149, 150), (151, 150), (400, 150)]
)
def test_rescaling_preserves_the_total_joint_displacement(variant, steps, length):
    arrays = random_trajectory(steps, steps)
    out = standardise(arrays, length=length, variant=variant, rescale_deltas=True).arrays
    assert out["actions"].shape == (length, 8) and out["proprio"].shape == (length, 8)
    assert set(np.unique(out["actions"][:, 7])) <= {-1.0, 1.0}
    if variant == DIRECT and steps > length:
        return  # direct truncation drops the motion of the steps it drops
    np.testing.assert_allclose(
        out["actions"][:, :7].sum(0), arrays["actions"][:, :7].sum(0), atol=1e-5
    )


@pytest.mark.parametrize("rescale", [False, True])
def test_direct_truncation_keeps_recorded_deltas(rescale):
    out = standardise(LONG, length=6, variant=DIRECT, rescale_deltas=rescale).arrays
    np.testing.assert_array_equal(out["actions"], LONG["actions"][[0, 1, 2, 3, 4, 9]])


@pytest.mark.parametrize("variant, rescale", AS_RECORDED + RESCALED)
def test_standard_length_is_left_unchanged(variant, rescale):
    result = standardise(SHORT, length=4, variant=variant, rescale_deltas=rescale)
    np.testing.assert_array_equal(result.index, [0, 1, 2, 3])
    for name, value in SHORT.items():
        np.testing.assert_array_equal(result.arrays[name], value, err_msg=name)


def test_single_step_trajectory():
    one = trajectory([2], [-1])
    for variant, rescale in AS_RECORDED + RESCALED:
        out = standardise(one, length=3, variant=variant, rescale_deltas=rescale).arrays
        assert (out["proprio"] == one["proprio"][0]).all()
        gripper = out["actions"][:, 7].tolist()
        joint0 = out["actions"][:, 0].tolist()
        assert gripper == [-1, -1, -1]
        # end (and mirror: nothing to reflect) hold after the step; CEILing repeats it; so does
        # interpolation as recorded, while rescaled interpolation holds before it
        if variant in (END, MIRROR):
            assert joint0 == [2, 0, 0], variant
        else:
            assert joint0 == ([0, 0, 2] if rescale else [2, 2, 2]), (variant, rescale)


def test_mirror_extension_of_two_steps_walks_back_and_forth():
    two = trajectory([1, 3], [1, -1])
    result = standardise(two, length=6, variant=MIRROR)  # walk 0 1 0 1 0 1: exactly 6 steps
    np.testing.assert_array_equal(result.index, [0, 1, 0, 1, 0, 1])
    np.testing.assert_array_equal(result.arrays["actions"][:, 0], [1, 3, 1, 3, 1, 3])
    np.testing.assert_array_equal(result.arrays["actions"][:, 7], [1, -1, 1, -1, 1, -1])
    rescaled = standardise(two, length=6, variant=MIRROR, rescale_deltas=True)
    np.testing.assert_array_equal(rescaled.arrays["actions"][:, 0], [1, -1, 1, -1, 1, 3])


def test_episode_object_is_accepted():
    episode = make_episode(length=5)
    result = standardise(episode, length=8, variant=INTERP)
    assert set(result.arrays) == {
        "frames", "scene_frames", "proprio", "actions", "source", "feedback", "stages",
    }
    assert result.arrays["frames"].shape == (8, 128, 128, 3)
    np.testing.assert_array_equal(result.arrays["stages"], episode.stages[result.index])
    np.testing.assert_array_equal(result.arrays["scene_frames"], episode.scene_frames[result.index])


def test_input_is_not_modified():
    before = {name: value.copy() for name, value in SHORT.items()}
    for variant, rescale in AS_RECORDED + RESCALED:
        standardise(SHORT, length=7, variant=variant, rescale_deltas=rescale)
        standardise(SHORT, length=3, variant=variant, rescale_deltas=rescale)
    for name, value in before.items():
        np.testing.assert_array_equal(SHORT[name], value)


def test_standardise_rejects_bad_input():
    with pytest.raises(ValueError, match="unknown standardisation variant"):
        standardise(SHORT, variant="stretch")
    with pytest.raises(ValueError, match="at least 2"):
        standardise(SHORT, length=1)
    with pytest.raises(ValueError, match="proprio"):
        standardise({"actions": SHORT["actions"]})
    with pytest.raises(ValueError, match="feedback has 3 steps"):
        standardise({**SHORT, "feedback": SHORT["feedback"][:3]})
    with pytest.raises(ValueError, match="empty"):
        standardise({"proprio": np.zeros((0, 8)), "actions": np.zeros((0, 8))})
    with pytest.raises(ValueError, match="cannot rescale"):
        standardise(SHORT, variant=CEILING, rescale_deltas=True)


# --- feedback delay compensation --------------------------------------------------------------

FEEDBACK = np.array([C, C, C, C, C, G, C, C, B, C, C, C, I, C, C, C, C], np.uint8)
#                    0  1  2  3  4  5  6  7  8  9 10 11 12 13 14 15 16


def test_correction_segments():
    assert correction_segments(FEEDBACK) == [(0, 5), (6, 8), (9, 12), (13, 17)]
    assert correction_segments(np.array([C, C, I, C, G, C], np.uint8)) == [(0, 2), (3, 4), (5, 6)]
    assert correction_segments(np.array([G, B, I], np.uint8)) == []
    assert correction_segments(np.array([], np.uint8)) == []
    assert correction_segments(np.full(4, C, np.uint8)) == [(0, 4)]


def test_compensate_delay_drops_the_start_of_every_segment():
    weights = np.arange(1, 18, dtype=np.float32)
    out = compensate_delay(weights, FEEDBACK, k=3)
    # segment at the start (5 steps), shorter than k (2), exactly k (3), at the end (4)
    expected = [0, 0, 0, 4, 5, 6, 0, 0, 9, 0, 0, 0, 13, 0, 0, 0, 17]
    np.testing.assert_array_equal(out, expected)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(weights, np.arange(1, 18))  # pure


def test_compensate_delay_default_k_and_k_zero():
    feedback = np.array([G] * 2 + [C] * 12 + [G], np.uint8)
    ones = np.ones(15)
    assert compensate_delay(ones, feedback).tolist() == [1, 1] + [0] * 10 + [1, 1, 1]
    assert compensate_delay(ones, feedback, k=0).tolist() == [1] * 15
    assert compensate_delay(ones, feedback, k=12).tolist() == [1, 1] + [0] * 12 + [1]


def test_compensate_delay_rejects_bad_input():
    with pytest.raises(ValueError, match="k >= 0"):
        compensate_delay(np.ones(3), np.zeros(3, np.uint8), k=-1)
    with pytest.raises(ValueError, match="shape"):
        compensate_delay(np.ones(3), np.zeros(4, np.uint8))


# --- feedback factor and weights --------------------------------------------------------------


def test_alpha_constant():
    assert alpha_constant(0.7) == 0.7
    assert alpha_constant(0) == 0.0
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError):
            alpha_constant(bad)


def test_alpha_ceil_threshold_at_ten_corrections():
    assert alpha_ceil(100, 50, 0) == 1.0
    assert alpha_ceil(100, 50, 9) == 1.0
    assert alpha_ceil(100, 50, 10) == 15.0
    assert alpha_ceil(3, 2, 10) == 0.5
    assert alpha_ceil(0, 0, 10) == 0.0
    assert alpha_ceil(11, 0, 11) == 1.0


@pytest.mark.parametrize(
    "n_pos, n_neg, n_cor, frequency, alpha",
    [
        (60, 40, 0, 0.0, 1.5),
        (60, 40, 9, 0.09, 1.5),
        (60, 40, 10, 0.1, 1.2),  # exactly 0.1
        (7, 3, 1, 0.1, 1.2),
        (60, 40, 11, 0.11, 1.2),
        (60, 40, 29, 0.29, 1.2),
        (60, 40, 30, 0.3, 0.8),  # exactly 0.3
        (6, 4, 3, 0.3, 0.8),
        (60, 40, 31, 0.31, 0.8),
        (999, 1, 99, 0.099, 1.5),
        (999, 1, 101, 0.101, 1.2),
        (1, 9, 50, 5.0, 0.8),
        (0, 0, 0, 0.0, 1.5),  # nothing yet
        (0, 0, 5, math.inf, 0.8),  # only corrections
    ],
)
def test_alpha_correction_frequency(n_pos, n_neg, n_cor, frequency, alpha):
    assert correction_frequency(n_pos, n_neg, n_cor) == pytest.approx(frequency)
    assert alpha_correction_frequency(n_pos, n_neg, n_cor) == alpha


def test_correction_frequency_thresholds_are_exact_for_any_total():
    for total in range(10, 1001, 10):
        assert alpha_correction_frequency(total, 0, total // 10) == 1.2
        assert alpha_correction_frequency(0, total, total // 10 - 1) == 1.5
        assert alpha_correction_frequency(total // 2, total - total // 2, 3 * total // 10) == 0.8
        assert alpha_correction_frequency(total, 0, 3 * total // 10 - 1) == 1.2


def test_counts_must_not_be_negative():
    with pytest.raises(ValueError):
        alpha_ceil(-1, 0, 10)
    with pytest.raises(ValueError):
        alpha_correction_frequency(1, 0, -1)


def test_feedback_counts_are_agent_steps_and_correction_steps():
    feedback = np.array([G, G, G, B, C, C, I, G], np.uint8)
    source = np.array([D, D, A, A, H, H, H, A], np.uint8)
    assert feedback_counts(feedback, source) == (2, 1, 2)
    assert feedback_counts(feedback, source, count_demos=True) == (4, 1, 2)


def test_step_weights_per_label():
    weights = step_weights(np.array([G, B, C, I, C, G], np.uint8), alpha=1.2)
    np.testing.assert_array_equal(weights, np.array([1, 0, 1.2, 0, 1.2, 1], np.float32))
    assert weights.dtype == np.float32
    assert step_weights(np.array([], np.uint8), 1.5).shape == (0,)
    with pytest.raises(ValueError, match="unknown feedback"):
        step_weights(np.array([G, 7], np.uint8), 1.0)


def test_sirius_downweight_before_each_takeover():
    source = np.array([A, A, A, A, A, H, H, A, A, H, A], np.uint8)
    weights = np.arange(1, 12, dtype=np.float32)
    out = sirius_downweight(weights, source, n=3, factor=0.5)
    np.testing.assert_array_equal(out, [1, 2, 1.5, 2, 2.5, 6, 7, 4, 4.5, 10, 11])
    assert out.dtype == np.float32
    np.testing.assert_array_equal(weights, np.arange(1, 12))  # pure


def test_sirius_downweight_at_the_episode_start_and_after_demo_steps():
    def downweighted(source, **window):
        weights = sirius_downweight(np.ones(len(source)), np.array(source, np.uint8), **window)
        return weights.tolist()

    assert downweighted([H, H, A], n=5) == [1, 1, 1]
    assert downweighted([A, A, H, A], n=5) == [0, 0, 1, 1]
    assert downweighted([D, D, A, H, A], n=5, factor=0.25) == [1, 1, 0.25, 1, 1]
    assert downweighted([A, A, H], n=0) == [1, 1, 1]
    assert downweighted([A] * 19 + [H]) == [1] * 4 + [0] * 15 + [1]  # defaults: 15 steps, weight 0
