"""The sub-stage tracker on synthetic inputs."""

import numpy as np

from aia_engine.tasks.stages import DECIDE_DISTANCE, StageTracker, heads_toward


def tracker(n=4):
    return StageTracker(n, start=np.zeros(3), first_subgoal=np.array([1.0, 0.0, 0.0]))


def test_correct_trajectory_waits_until_the_arm_has_moved():
    t = tracker()
    assert not t.update(np.array([DECIDE_DISTANCE * 0.5, 0, 0]), [False] * 3, False)[0]
    assert not t.trajectory_decided
    assert t.update(np.array([DECIDE_DISTANCE, 0, 0]), [False] * 3, False)[0]


def test_wrong_first_motion_is_final():
    t = tracker()
    t.update(np.array([0, DECIDE_DISTANCE, 0]), [False] * 3, False)
    # Heading right afterwards does not undo a wrong first motion.
    reached = t.update(np.array([1.0, 0, 0]), [True, True, True], True)
    assert not reached.any()


def test_stages_are_cumulative_in_order():
    t = tracker()
    t.update(np.array([0.1, 0, 0]), [False, True, False], False)  # stage 3 before stage 2
    assert t.reached.tolist() == [True, False, False, False]
    t.update(np.array([0.1, 0, 0]), [True, False, False], False)
    assert t.reached.tolist() == [True, True, False, False]
    t.update(np.array([0.1, 0, 0]), [False, True, False], False)
    assert t.reached.tolist() == [True, True, True, False]
    # Once reached, a stage stays reached.
    t.update(np.array([0.1, 0, 0]), [False, False, False], False)
    assert t.reached.tolist() == [True, True, True, False]


def test_success_completes_the_last_stage_only_after_the_others():
    t = tracker()
    t.update(np.array([0.1, 0, 0]), [True, False, False], True)
    assert not t.reached[-1]
    t.update(np.array([0.1, 0, 0]), [False, True, False], True)
    assert t.reached.all()


def test_heads_toward_angle_limit():
    assert heads_toward(np.array([1.0, 0.99, 0]), np.array([1.0, 0, 0]))  # ~44.7 deg
    assert not heads_toward(np.array([1.0, 1.01, 0]), np.array([1.0, 0, 0]))  # ~45.3 deg
