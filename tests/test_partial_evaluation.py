"""An evaluation stopped part-way goes on from its next episode, with the same record as one run
through; what it left is ignored by name when it belongs to another evaluation or is damaged."""

from __future__ import annotations

import json
import os
import shutil

import pytest

from aia_engine.data.doctor import examine
from aia_engine.data.journal import read_journal
from aia_engine.data.locations import cache_dir
from aia_engine.data.partial_evaluation import FORMAT, PartialEvaluation, load_partial
from aia_engine.data.session import Session, SessionSpec
from aia_engine.teach.loop import Progress, run_session
from aia_engine.teach.sessions import create_session
from aia_engine.teach.simulated import teacher_for

IDENTITY = {"checkpoint_sha256": "ab" * 32, "task": "push_button", "episodes": 3, "seed": 0, "keep": 2,
            "keep_every": 2}
SEEDS = [101, 102, 103]


def outcome(seed, success=True):
    return {"seed": seed, "success": success, "length": 40, "stages": [True, True, success]}


def written(tmp_path, outcomes=(), seconds=0.0, identity=IDENTITY):
    partial = PartialEvaluation(tmp_path / "round_00.partial.json", dict(identity), 3)
    for o in outcomes:
        partial.add(o, seconds / len(outcomes))
    return partial.path


def test_a_partial_evaluation_reads_back_as_written(tmp_path):
    path = written(tmp_path, [outcome(101), outcome(102, False)], seconds=3.0)
    partial, problem = load_partial(path, IDENTITY, SEEDS, 3)
    assert problem is None and partial.done == 2 and partial.seconds == pytest.approx(3.0)
    assert partial.outcomes == [outcome(101), outcome(102, False)]
    partial.add(outcome(103), 1.5)
    again, _ = load_partial(path, IDENTITY, SEEDS, 3)
    assert again.done == 3 and again.seconds == pytest.approx(4.5)
    partial.remove()
    assert not path.exists() and load_partial(path, IDENTITY, SEEDS, 3)[1] is None  # none: no problem


@pytest.mark.parametrize("change, problem", [
    (lambda d: d["evaluation"].update(checkpoint_sha256="cd" * 32), "written for another evaluation"),
    (lambda d: d["evaluation"].update(episodes=50), "written for another evaluation"),
    (lambda d: d.update(format="other/1"), f"not a partial evaluation ({FORMAT})"),
    (lambda d: d["outcomes"][1].update(seed=999), "outcome 1 is not the outcome of an episode on seed 102"),
    (lambda d: d["outcomes"][0].update(length=0), "outcome 0 is not the outcome"),
    (lambda d: d["outcomes"][0].update(success=1), "outcome 0 is not the outcome"),
    (lambda d: d["outcomes"][0].update(stages=[True]), "outcome 0 is not the outcome"),
    (lambda d: d["outcomes"][0].update(extra=1), "outcome 0 is not the outcome"),
    (lambda d: d.update(outcomes=[outcome(101)] * 4), "its outcomes are not a list of at most 3"),
    (lambda d: d.update(seconds=-1), "its seconds are not a duration"),
])
def test_a_partial_evaluation_of_another_evaluation_or_a_damaged_one_is_ignored_by_name(tmp_path, change, problem):
    path = written(tmp_path, [outcome(101), outcome(102)], seconds=2.0)
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    partial, found = load_partial(path, IDENTITY, SEEDS, 3)
    assert partial.done == 0 and partial.seconds == 0.0
    assert found.startswith("round_00.partial.json") and problem in found


def test_a_partial_evaluation_that_is_not_json_or_not_a_file_is_ignored(tmp_path):
    path = tmp_path / "round_00.partial.json"
    path.write_bytes(b"{\"format\": ")
    assert "cannot be read" in load_partial(path, IDENTITY, SEEDS, 3)[1]
    path.unlink()
    os.mkfifo(path)
    partial, problem = load_partial(path, IDENTITY, SEEDS, 3)  # never opened for reading: it would block
    assert partial.done == 0 and "a FIFO (named pipe)" in problem


class Stop(Exception):
    pass


def session_with_eval_episodes(path, episodes):
    """push_button, two demonstrations, two pre-training updates, no rounds: round 0's
    evaluation is the session's last work."""
    spec = SessionSpec(task="push_button", method="ceil", teacher="typical", rounds=0, episodes_per_round=1,
                       initial_demos=2, seed=0, eval_episodes=episodes, eval_workers=1, pretrain_updates=2,
                       finetune_epochs=1)
    return create_session(spec, path)


def stop_after_first(round_, done):
    if done == 1:
        raise Stop


def evaluation_record(session) -> dict:
    return json.loads(session.eval_path(0).read_text())


def evaluated_events(session) -> list[dict]:
    return [e for e in read_journal(session.path / "journal.jsonl").events if e["event"] == "evaluated"]


def test_a_stopped_evaluation_goes_on_from_its_next_episode_with_the_record_of_one_run_through(tmp_path):
    session = session_with_eval_episodes(tmp_path / "s", 2)
    with pytest.raises(Stop):
        run_session(session, teacher_for(session.spec), Progress(eval_episode=stop_after_first))
    partial = session.partial_eval_path(0)
    first = json.loads(partial.read_text())["outcomes"]
    assert len(first) == 1 and session.kept_eval_path(0, 0).is_file()
    assert examine(session.path).healthy  # the doctor sees an evaluation to go on with, not an orphan

    twin = Session.open(shutil.copytree(session.path, tmp_path / "twin"))
    session.kept_eval_path(0, 0).write_bytes(b"\0" * 64)  # this one starts over: its kept episode is gone

    messages, counts = [], []
    run_session(session, teacher_for(session.spec), Progress(message=messages.append,
                                                             eval_episode=lambda r, done: counts.append(done)))
    assert any("ignored what a stopped evaluation left" in m and "evaluating from the first episode" in m
               for m in messages)
    assert counts == [1, 2]
    shutil.rmtree(cache_dir() / "evaluations")  # the twin must not take the finished evaluation from the cache

    messages, counts = [], []
    run_session(twin, teacher_for(twin.spec), Progress(message=messages.append,
                                                       eval_episode=lambda r, done: counts.append(done)))
    assert any("evaluation goes on from episode 2 of 2" in m for m in messages)
    assert counts == [1, 2]  # where it went on, then the one episode it ran
    resumed, through = evaluation_record(twin), evaluation_record(session)
    assert resumed["outcomes"][0] == first[0]
    assert resumed["outcomes"] == through["outcomes"] and resumed["success_rate"] == through["success_rate"]
    assert resumed["stage_rates"] == through["stage_rates"] and resumed["episodes"] == 2
    for s in (session, twin):
        assert not s.partial_eval_path(0).exists()  # gone once the evaluation is journaled
        assert len(evaluated_events(s)) == 1 and evaluated_events(s)[0]["kept_episodes"] == 2
        assert examine(s.path).healthy


def test_what_a_stopped_evaluation_left_for_a_round_already_evaluated_is_an_orphan(tmp_path):
    session = session_with_eval_episodes(tmp_path / "s", 1)
    run_session(session, teacher_for(session.spec))
    session.partial_eval_path(0).write_text("{}")
    exam = examine(session.path)
    assert [f.file for f in exam.findings] == ["evals/round_00.partial.json"]
