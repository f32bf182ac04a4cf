"""Teachers at the paper's time scale: the simulated teachers' times are seconds, counted in
control steps at the simulator's rate; the keyboard moves the hand at CEILing's rate."""

from dataclasses import replace

import numpy as np
import pytest

from aia_engine.aia import DEFAULT_DELAY_STEPS
from aia_engine.sim.world import CONTROL_HZ
from aia_engine.tasks.base import Command
from aia_engine.teach.events import Move, TakeOver
from aia_engine.teach.keyboard import KEY_STEP_M, KEY_YAW_STEP_RAD
from aia_engine.teach.simulated import (
    PROFILES,
    STEP_S,
    SimulatedHuman,
    TeacherProfile,
    seconds_to_steps,
)


def test_seconds_become_steps_at_the_control_rate():
    assert CONTROL_HZ == 20 and STEP_S == 0.05
    assert seconds_to_steps(0.3) == 6
    assert seconds_to_steps(0.05) == 1
    assert seconds_to_steps(0.15) == 3 and seconds_to_steps(1.25) == 25  # no float slip
    # The paper's 10-step delay truncation is half a second of correction.
    assert seconds_to_steps(0.5) == DEFAULT_DELAY_STEPS


# profile -> notice, reaction, transition, agree, min hold, max hold: seconds, then steps
PROFILE_TIMES = {
    "expert": ((0.1, 0.15, 0.15, 0.2, 0.4, 3.0), (2, 3, 3, 4, 8, 60)),
    "typical": ((0.15, 0.3, 0.3, 0.15, 0.3, 2.0), (3, 6, 6, 3, 6, 40)),
    "novice": ((0.25, 0.5, 0.5, 0.1, 0.2, 1.25), (5, 10, 10, 2, 4, 25)),
}
TIMES = ("notice", "reaction", "transition", "agree", "min_hold", "max_hold")


@pytest.mark.parametrize("name", PROFILE_TIMES)
def test_profiles_are_set_in_seconds(name):
    p = PROFILES[name]
    seconds, steps = PROFILE_TIMES[name]
    assert tuple(getattr(p, f"{t}_s") for t in TIMES) == seconds
    assert tuple(getattr(p, f"{t}_steps") for t in TIMES) == steps
    recorded = p.as_dict()  # what a session records: the seconds, the rate and the steps
    assert recorded["control_hz"] == 20 and recorded["reaction_s"] == seconds[1]
    assert recorded["reaction_steps"] == steps[1]


def test_a_profile_time_shorter_than_a_step_is_refused():
    typical = PROFILES["typical"]
    with pytest.raises(ValueError, match="reaction_s must be at least one control step"):
        replace(typical, reaction_s=0.01)
    with pytest.raises(ValueError, match="min_hold_s exceeds max_hold_s"):
        replace(typical, min_hold_s=3.0)


class StillRobot:
    def ee_position(self):
        return np.zeros(3)


class FixedOracleEnv:
    """An environment whose oracle always asks for 1 cm along x and whose arm never moves."""

    robot = StillRobot()

    class task:
        @staticmethod
        def oracle():
            return Command(dpos=np.array([0.01, 0.0, 0.0]), dyaw=0.02, gripper=1.0)

    @staticmethod
    def oracle_action():
        return np.r_[np.full(7, 0.02), 1.0]


def test_the_teacher_takes_over_after_its_delays_and_corrects_at_the_oracles_speed():
    quiet = TeacherProfile(
        "quiet", "no noise", notice_s=0.15, reaction_s=0.3, transition_s=0.3, command_noise=0.0,
        agree_s=0.15, min_hold_s=0.3, max_hold_s=2.0, miss_probability=0.0,
    )
    env, teacher = FixedOracleEnv(), SimulatedHuman(quiet)
    teacher.reset(env, seed=0)
    wrong = np.r_[np.full(7, -0.05), 1.0]
    in_control, moves, took_over_at = False, [], None
    for step in range(20):
        events = teacher.events(env, wrong, in_control)
        if any(isinstance(e, TakeOver) for e in events):
            took_over_at, in_control = step, True
        moves += [e for e in events if isinstance(e, Move)]
    # 3 steps to notice (0.15 s), 6 more to react (0.3 s): control from step 3 + 6 - 1 = 8.
    assert took_over_at == quiet.notice_steps + quiet.reaction_steps - 1 == 8
    # Its first 6 commands (0.3 s) blend toward the oracle's step, then it is the oracle's step.
    dx = [m.dpos[0] for m in moves]
    np.testing.assert_allclose(dx[:6], [0.01 * k / 6 for k in range(1, 7)], rtol=1e-12)
    np.testing.assert_allclose(dx[6:], 0.01, rtol=1e-12)
    assert all(m.dyaw == pytest.approx(0.02) for m in moves[6:])


def test_keyboard_rates_are_ceilings():
    assert KEY_STEP_M == pytest.approx(0.9 * 0.01)  # about 1 cm a step per held axis
    assert KEY_YAW_STEP_RAD == pytest.approx(0.9 * 0.04)
    assert KEY_STEP_M * CONTROL_HZ == pytest.approx(0.18)  # m/s
    # The app sends the step the engine's hello gives it (test_tui.py checks the moves it sends).


def test_a_held_key_moves_the_hand_about_a_centimetre_a_step():
    from aia_engine.tasks.env import TaskEnv

    env = TaskEnv("push_button")
    try:
        for axis in range(3):
            for sign in (1, -1):
                env.reset(0)
                command = np.zeros(3)
                command[axis] = sign * KEY_STEP_M
                for _ in range(5):  # the arm gets going
                    env.step(env.command_action(command, 0.0, 1.0))
                start = env.robot.ee_position().copy()
                for _ in range(10):
                    env.step(env.command_action(command, 0.0, 1.0))
                per_step = (env.robot.ee_position() - start) / 10
                assert 0.007 <= sign * per_step[axis] <= 0.011, (axis, sign, per_step)
                assert np.abs(np.delete(per_step, axis)).max() < 0.0015, (axis, sign, per_step)
        env.reset(0)
        for _ in range(5):
            env.step(env.command_action(np.zeros(3), KEY_YAW_STEP_RAD, 1.0))
        yaw = env.robot.ee_yaw()
        for _ in range(10):
            env.step(env.command_action(np.zeros(3), KEY_YAW_STEP_RAD, 1.0))
        assert 0.025 <= (env.robot.ee_yaw() - yaw) / 10 <= 0.04
    finally:
        env.close()
