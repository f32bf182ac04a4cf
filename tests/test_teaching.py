"""The teaching loop end to end: sessions are written and refuse misuse (kills and resumes:
tests/test_faults.py)."""

import json
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from aia_engine.aia import correction_segments
from aia_engine.bench.oracle import run_oracle
from aia_engine.cli import main
from aia_engine.data.episode import load_episode
from aia_engine.data.journal import read_journal
from aia_engine.data.labels import Feedback, Source
from aia_engine.data.lock import SessionLock, SessionLockedError
from aia_engine.data.session import Session, SessionSpec
from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.methods import method, methods
from aia_engine.teach.processing import build_training_set
from aia_engine.teach.rollout import run_teaching_episode
from aia_engine.teach.sessions import create_session
from aia_engine.teach.simulated import PROFILES, SimulatedHuman, teacher_for

TINY = ["--task", "push_button", "--rounds", "1", "--episodes-per-round", "2", "--demos", "2",
        "--eval-episodes", "2", "--workers", "1", "--pretrain-updates", "2", "--finetune-epochs", "1"]


def created_session(tmp_path):
    """A session as `aia run` creates it, before any work (what a lock or a version check needs)."""
    spec = SessionSpec(task="push_button", method="bc", rounds=1, episodes_per_round=2, initial_demos=2,
                       eval_episodes=2, eval_workers=1, pretrain_updates=2, finetune_epochs=1)
    return create_session(spec, str(tmp_path / "s")).path


def check_session(path, rounds=1, per_round=2, demos=2):
    session = Session.open(path)
    state = session.state()
    assert state.finished
    assert sorted(state.demos) == list(range(demos))
    assert sorted(state.episodes) == [(r, k) for r in range(1, rounds + 1) for k in range(per_round)]
    assert sorted(state.trained) == sorted(state.evaluated) == list(range(rounds + 1))
    events = read_journal(path / "journal.jsonl").events
    saved = [(e["round"], e["index"]) for e in events if e["event"] == "episode_saved"]
    assert len(saved) == len(set(saved)), "an episode was journaled twice"
    for e in events:
        if "file" in e:
            assert (path / e["file"]).exists(), e["file"]
    for (r, k), e in state.episodes.items():
        ep = load_episode(path / e["file"], frames=False)
        assert ep.seed == e["seed"] and ep.length == e["length"]
    return session


def test_tiny_headless_run_writes_a_valid_session(tmp_path):
    path = tmp_path / "s"
    assert main(["run", *TINY, "--method", "aia", "--session", str(path)]) == 0
    session = check_session(path)
    assert session.description["method"]["name"] == "aia"
    assert json.loads((path / "evals" / "round_01.json").read_text())["episodes"] == 2
    assert not (path / "lock").exists()
    # The comparison table reads it: AIA's round 0 is its own BC (on its standardised
    # demonstrations), not the BC-2 baseline; round 1 is the method.
    out = tmp_path / "cmp.md"
    assert main(["bench", "compare", str(path), "--out", str(out)]) == 0
    rows = json.loads(out.with_suffix(".json").read_text())["rows"]
    assert [(r["method"], r["round"], r["seeds"]) for r in rows] == [("aia", 0, 1), ("aia", 1, 1)]
    assert "BC-2 (round 0)" not in out.read_text()


class AlwaysWrong:
    """An agent that always pushes the arm up and away: the teacher must step in."""

    def reset(self):
        pass

    def act(self, obs):
        return np.array([0.0, -0.05, 0.0, 0.05, 0.0, 0.0, 0.0, 1.0], np.float32)


class OracleAgent:
    def __init__(self, env):
        self.env = env

    def reset(self):
        pass

    def act(self, obs):
        return self.env.oracle_action()


def test_simulated_teacher_takes_over_when_the_agent_goes_wrong_and_releases_after():
    env = TaskEnv("pick_and_lift")
    teacher = SimulatedHuman(PROFILES["typical"])
    ep = run_teaching_episode(env, AlwaysWrong(), teacher, seed=3)
    p = PROFILES["typical"]
    first_teacher = int(np.argmax(ep.source == Source.TEACHER))
    assert ep.source[first_teacher] == Source.TEACHER
    # It noticed after notice_steps and reacted reaction_steps later ...
    assert first_teacher == p.notice_steps + p.reaction_steps - 1
    # ... having marked the agent's steps bad from the moment it noticed.
    assert (ep.feedback[p.notice_steps - 1 : first_teacher] == Feedback.BAD).all()
    assert (ep.feedback[: p.notice_steps - 1] == Feedback.GOOD).all()
    # The agent never agrees, so the teacher holds until its limit, then releases.
    teacher_run = np.flatnonzero(ep.source[first_teacher:] != Source.TEACHER)
    assert len(teacher_run) and teacher_run[0] == p.max_hold_steps  # it held exactly that long
    # With an agent that does the right thing, nobody takes over.
    calm = run_teaching_episode(env, OracleAgent(env), SimulatedHuman(PROFILES["typical"]), seed=3)
    assert calm.success and (calm.source == Source.AGENT).all() and (calm.feedback == Feedback.GOOD).all()
    env.close()


@pytest.mark.parametrize("task, seed", [("push_button", 3), ("take_lid_off_saucepan", 1_000_000_000)])
def test_a_proactive_teacher_demonstrates_the_whole_episode(task, seed):
    # In control from the first step, it must not let go after a correction's length: under
    # the proactive protocol a release is ignored, and a teacher that stopped moving would leave
    # the arm standing still to the step limit. Nor may its noise outlast its transition: with
    # noise to the end the hand never slowed below the oracle's settle speed above the lid's
    # knob, and hovered there to the step limit.
    env = TaskEnv(task)
    spec = SessionSpec(task=task, method="aia-proactive", teacher="typical")
    teacher = teacher_for(spec)
    assert teacher.demonstrates
    ep = run_teaching_episode(env, AlwaysWrong(), teacher, seed=seed, protocol="proactive")
    env.close()
    assert ep.success and ep.length < env.max_steps
    assert (ep.source == Source.TEACHER).all() and (ep.feedback == Feedback.CORRECTION).all()
    assert not teacher_for(replace(spec, method="aia")).demonstrates


def test_method_weights_follow_the_paper_and_ceil(tmp_path):
    env = TaskEnv("pick_and_lift")
    ep = run_teaching_episode(env, AlwaysWrong(), SimulatedHuman(PROFILES["expert"]), seed=1)
    env.close()
    # CEIL, HG-DAgger and IWR standardise as CEILing does: every trajectory 150 steps, each
    # output step's labels (and weight) those of the recorded step it was taken from.
    ceil = build_training_set([], [ep], method("ceil"))
    e, w = ceil.episodes[0], ceil.weights[0]
    assert e.length == len(w) == 150
    fb, src = e.feedback, e.source
    assert (w[fb == Feedback.BAD] == 0).all() and (w[fb == Feedback.GOOD] == 1).all()
    assert ceil.counts.n_cor >= 10 and ceil.alpha == pytest.approx((ceil.counts.n_pos + ceil.counts.n_neg) / ceil.counts.n_cor)
    assert np.allclose(w[fb == Feedback.CORRECTION], ceil.alpha)
    # HG-DAgger as CEILing's dagger: agent steps 0, corrections weighted by Eq. 1's alpha.
    hg = build_training_set([], [ep], method("hg_dagger"))
    assert hg.alpha == ceil.alpha
    hw, hfb = hg.weights[0], hg.episodes[0].feedback
    assert (hw[hg.episodes[0].source == Source.AGENT] == 0).all()
    assert np.allclose(hw[hfb == Feedback.CORRECTION], ceil.alpha)
    aia = build_training_set([], [ep], method("aia"))
    assert aia.episodes[0].length == 150 and len(aia.weights[0]) == 150
    assert aia.alpha == 0.8  # F_cor >= 0.3 with an agent that is always wrong
    # Standardised to the demonstrations' median length (here 3 fake demos of 20, 30, 41 steps).
    demos = [
        replace(ep, **{k: getattr(ep, k)[:n] for k in ("frames", "proprio", "actions", "stages")},
                source=np.full(n, Source.DEMO), feedback=np.full(n, Feedback.GOOD), scene_frames=None)
        for n in (20, 30, 41)
    ]
    by_demos = build_training_set(demos, [ep], method("aia-len-demos"))
    assert [e.length for e in by_demos.episodes] == [30, 30, 30, 30]
    # Delay compensation on the recorded time line: the first 10 steps of each correction
    # segment weigh nothing, the rest alpha.
    delayed = replace(method("ceil"), delay_truncation=10, standardise=None)
    w10 = build_training_set([], [ep], delayed).weights[0]
    for start, end in correction_segments(ep.feedback):
        assert (w10[start : min(start + 10, end)] == 0).all()
        assert np.allclose(w10[start + 10 : end], ceil.alpha)
    # IWR as CEILing's iwr: every agent step 1 (bad marks ignored), corrections Eq. 1's alpha.
    iwr = build_training_set([], [ep], method("iwr"))
    wi, ifb = iwr.weights[0], iwr.episodes[0].feedback
    assert (wi[iwr.episodes[0].source == Source.AGENT] == 1).all()
    assert np.allclose(wi[ifb == Feedback.CORRECTION], ceil.alpha)
    assert {"bc", "eva", "iwr", "hg_dagger", "ceil", "aia"} <= set(methods())


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    path = created_session(tmp_path)
    with SessionLock(path):
        with pytest.raises(SessionLockedError, match=f"process {os.getpid()}"):
            SessionLock(path).acquire()


def test_a_stale_lock_from_a_dead_process_is_taken_over(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (tmp_path / "lock").write_text(json.dumps({"pid": int(dead.stdout), "host": os.uname().nodename, "started": 0}))
    with SessionLock(tmp_path) as lock:
        assert lock.held


@pytest.mark.parametrize("flags, problem", [
    (["--method", "magic"], "unknown method 'magic'"),
    (["--method", "aia", "--teacher", "genius"], "unknown teacher profile 'genius'"),
])
def test_unknown_names_exit_2(capsys, flags, problem, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["run", "--task", "push_button", *flags, "--session", str(tmp_path / "s")])
    assert info.value.code == 2 and problem in capsys.readouterr().err


def test_resume_refuses_what_is_not_a_session(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hello")
    assert main(["resume", str(tmp_path)]) == 1
    assert "is not a session directory" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_resume_refuses_an_incompatible_version(tmp_path, capsys):
    path = created_session(tmp_path)
    description = json.loads((path / "session.json").read_text())
    description["schema"] = 99
    (path / "session.json").write_text(json.dumps(description))
    before = (path / "journal.jsonl").read_bytes()
    assert main(["resume", str(path)]) == 1
    assert "schema 99" in capsys.readouterr().err
    assert (path / "journal.jsonl").read_bytes() == before


def test_the_oracle_benchmark_measures_a_teachers_proactive_demonstrations(tmp_path):
    env = TaskEnv("take_lid_off_saucepan", wrist_camera=False)
    typical = SimulatedHuman(PROFILES["typical"], demonstrates=True)
    length, ok, _ = run_oracle(env, 3, teacher=typical)
    again = run_oracle(env, 3, teacher=SimulatedHuman(PROFILES["typical"], demonstrates=True))[0]
    oracle_length, oracle_ok, _ = run_oracle(env, 3)
    env.close()
    assert ok and oracle_ok and length == again < env.max_steps
    assert length != oracle_length  # the teacher's own steps (its transition, its noise), not the oracle's
    out = tmp_path / "typical.json"
    # benchmark seed 7: scenes apart from the 50 of benchmark seed 0 that docs/results report
    assert main(["bench", "oracle", "--task", "push_button", "--episodes", "1", "--seed", "7",
                 "--teacher", "typical", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    assert figures["demonstrator"] == "typical" and figures["results"][0]["demonstrator"] == "typical"
    assert figures["results"][0]["success_rate"] == 1.0 and figures["results"][0]["demo_seconds"] is None
