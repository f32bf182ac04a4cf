"""The oracles' motion primitive on exact small cases, the settle rule, and the step limit."""

import numpy as np
import pytest

from aia_engine.bench.oracle import oracle_seed
from aia_engine.data.seeds import EVAL_BASE, RANGE, TEACH_BASE
from aia_engine.limits import MAX_EPISODE_STEPS, MAX_SEED
from aia_engine.sim.panda import CONTROL_DT, turn_toward
from aia_engine.tasks.base import (
    wrist_safe_yaw,
    DOWN, SETTLE_SPEED, Task, approach, braking_speed, limit_joint_speed,
)
from aia_engine.tasks.registry import task_class, task_names

V, A, DT = 0.1, 0.25, 0.05


def follow(goal, position=0.0, velocity=0.0, steps=200):
    """A point that moves exactly by each step: positions and velocities, step by step."""
    positions, velocities = [position], [velocity]
    for _ in range(steps):
        step = approach([positions[-1]], [velocities[-1]], [goal], V, A, DT)[0]
        positions.append(positions[-1] + step)
        velocities.append(step / DT)
    return np.array(positions), np.array(velocities)


def test_braking_speed_stops_exactly_in_whole_steps():
    # Three steps at 3, 2, 1 times a*dt cover a*dt^2 * 6.
    assert braking_speed(A * DT * DT * 6, A, DT) == pytest.approx(3 * A * DT)
    assert braking_speed(0.0, A, DT) == 0.0


def test_first_step_from_rest_accelerates_by_exactly_the_bound():
    step = approach([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.3, 0.0, 0.4], V, A, DT)
    np.testing.assert_allclose(step, A * DT * DT * np.array([0.6, 0.0, 0.8]))


def test_point_to_point_keeps_both_bounds_never_overshoots_and_settles():
    positions, velocities = follow(0.3)
    assert velocities.max() <= V + 1e-12
    assert np.abs(np.diff(velocities)).max() <= A * DT + 1e-12
    assert positions.max() <= 0.3 + 1e-12
    arrived = int(np.argmax(np.isclose(positions, 0.3, atol=1e-12, rtol=0)))
    assert 0 < arrived < 200
    np.testing.assert_allclose(positions[arrived:], 0.3, atol=1e-12, rtol=0)
    assert np.abs(velocities[arrived + 1:]).max() == 0.0
    # It cruised at the speed bound in between: 0.3 m at 0.1 m/s plus the ramps, ~3.4 s.
    assert np.isclose(velocities, V).any()
    assert 64 <= arrived <= 72


def test_a_short_move_never_reaches_cruise_speed():
    positions, velocities = follow(0.01)
    assert velocities.max() < V
    assert np.abs(np.diff(velocities)).max() <= A * DT + 1e-12
    assert positions.max() <= 0.01 + 1e-12
    assert positions[-1] == pytest.approx(0.01, abs=1e-12)


def test_motion_it_did_not_command_is_dropped_not_carried_on():
    # Moving fast sideways: the step points straight at the goal.
    step = approach([0.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.2, 0.0, 0.0], V, A, DT)
    np.testing.assert_allclose(step, [A * DT * DT, 0.0, 0.0])
    # Rushing at a goal 1 cm away: slowed at once to the braking envelope, and never past it.
    step = approach([0.0], [1.0], [0.01], V, A, DT)[0]
    assert step == pytest.approx(braking_speed(0.01, A, DT) * DT)
    assert step <= 0.01
    # At the goal nothing moves, however fast the arm was going.
    assert not approach([0.1, 0.2], [0.3, -0.3], [0.1, 0.2], V, A, DT).any()


def test_joint_speed_bound_scales_every_joint_alike():
    bound = 0.5 * CONTROL_DT
    delta = np.array([0.05, -0.025, 0.0, 0.01, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(limit_joint_speed(delta, 0.5), delta * (bound / 0.05))
    small = np.full(7, bound / 2)
    np.testing.assert_array_equal(limit_joint_speed(small, 0.5), small)


def test_turn_toward_bounds_the_turn_and_reaches_a_near_target():
    identity = (0.0, 0.0, 0.0, 1.0)
    half_turn_z = (0.0, 0.0, 1.0, 0.0)  # 180 degrees about z
    q = np.asarray(turn_toward(identity, half_turn_z, 0.1))
    np.testing.assert_allclose(q, [0.0, 0.0, np.sin(0.05), np.cos(0.05)], atol=1e-12)
    near = (0.0, 0.0, np.sin(0.02), np.cos(0.02))  # 0.04 rad away
    np.testing.assert_allclose(turn_toward(identity, near, 0.1), near)


class _Robot:
    def __init__(self, velocity, finger_speed=0.0):
        self.velocity = np.asarray(velocity, dtype=float)
        self.finger_speed = finger_speed

    def ee_velocity(self):
        return self.velocity

    def gripper_speed(self):
        return self.finger_speed


def _task(velocity, finger_speed=0.0) -> Task:
    task = task_class("pick_and_lift")()
    task.robot = _Robot(velocity, finger_speed)
    return task


def _settled(velocity, direction=None) -> bool:
    return _task(velocity).settled(direction)


def test_wrist_turn_keeps_the_margin_from_afar_but_not_once_arrived():
    from aia_engine.sim.panda import LOWER, UPPER

    # From afar: a target 0.1 rad short of the wrist's limit is refused for the one pi away.
    assert wrist_safe_yaw(-(UPPER[6] - 0.1), 0.0, np.pi) == pytest.approx(np.pi - (UPPER[6] - 0.1))
    # Arrived at a target 0.285 rad from the limit (inside the 0.3 margin, after the other
    # joints moved): the last 5 mrad are turned, not a half turn the other way.
    assert wrist_safe_yaw(-0.005, UPPER[6] - 0.29, np.pi) == pytest.approx(-0.005)
    assert wrist_safe_yaw(0.005, LOWER[6] + 0.29, np.pi) == pytest.approx(0.005)
    # Past the limit itself, even a short turn goes the other way.
    assert wrist_safe_yaw(-0.02, UPPER[6] - 0.01, np.pi) == pytest.approx(np.pi - 0.02)


def test_settled_means_stopped_or_already_on_the_next_phase():
    assert _settled([SETTLE_SPEED / 2, 0.0, 0.0])
    assert not _settled([0.05, 0.0, 0.0])
    # Arriving diagonally is not settled for a descent; descending already is.
    assert not _settled([0.05, 0.0, -0.05], DOWN)
    assert _settled([0.001, 0.0, -0.05], DOWN)


def test_the_hand_waits_at_rest_for_the_fingers_but_not_once_under_way():
    assert _task([0.0, 0.0, 0.0], finger_speed=-0.05).gripper_busy()
    assert not _task([0.0, 0.0, 0.0], finger_speed=-0.001).gripper_busy()
    assert not _task([0.0, 0.0, 0.05], finger_speed=-0.05).gripper_busy()


@pytest.mark.parametrize("name", task_names())
def test_every_task_runs_to_the_step_limit_of_300(name):
    assert task_class(name).max_steps == MAX_EPISODE_STEPS == 300


def test_benchmark_scenes_are_held_out_from_every_other_seed_range():
    seeds = [oracle_seed(s, i) for s in (0, 1, 999) for i in (0, 49, 99_999)]
    for seed in seeds:
        assert seed <= MAX_SEED
        assert seed >= 1000  # the tests and typed demonstration seeds are small
        assert not TEACH_BASE <= seed < TEACH_BASE + RANGE
        assert not EVAL_BASE <= seed < EVAL_BASE + RANGE
