"""What a front end is told about a session's progress: counts, totals and ETAs that move, a
mark the engine cannot record refused aloud, and `aia run` / `aia sessions` saying what is so."""

import json
import os

import pytest

from aia_engine.cli import main
from aia_engine.cli.session_commands import session_stage
from aia_engine.data.episode import load_episode
from aia_engine.data.labels import Feedback, Source
from aia_engine.data.session import Session, SessionSpec, SessionState
from aia_engine.teach.methods import method
from aia_engine.teach.progress import PhaseClock, eta_seconds
from aia_engine.teach.simulated import profile
from aia_tui.client import EngineClient
from test_server import Recorder


def test_eta_is_the_rate_so_far():
    assert eta_seconds(done=0, total=10, done_at_start=0, elapsed=5.0) is None  # nothing done yet
    assert eta_seconds(done=2, total=10, done_at_start=0, elapsed=4.0) == 16.0  # 2 s a unit, 8 left
    assert eta_seconds(done=12, total=20, done_at_start=10, elapsed=6.0) == 24.0  # resumed at 10
    assert eta_seconds(done=10, total=10, done_at_start=0, elapsed=7.0) == 0.0
    assert eta_seconds(done=3, total=0, done_at_start=0, elapsed=1.0) is None


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_phase_clock_counts_from_where_this_run_began():
    clock = FakeClock()
    demos = PhaseClock(20, done_at_start=None, clock=clock)
    clock.now += 30  # starting the simulator: not a demonstration's time
    first = demos.report(12)  # a resumed session: 12 recorded before
    assert first == {"done": 12, "total": 20, "fraction": 0.6, "eta_s": None, "elapsed_s": 0.0}
    clock.now += 4
    assert demos.report(13) == {"done": 13, "total": 20, "fraction": 0.65, "eta_s": 28.0, "elapsed_s": 4.0}
    training = PhaseClock(4, clock=clock)
    clock.now += 3
    assert training.report(1)["eta_s"] == 9.0
    clock.now += 9
    assert training.report(4) == {"done": 4, "total": 4, "fraction": 1.0, "eta_s": 0.0, "elapsed_s": 12.0}


TINY = dict(task="push_button", method="ceil", rounds=1, episodes_per_round=1, demos=3,
            eval_episodes=2, workers=1, pretrain_updates=2, finetune_epochs=2)


def test_every_long_phase_streams_a_count_a_total_and_an_eta(tmp_path):
    with EngineClient.start_new(**TINY, teacher="typical", sessions_dir=str(tmp_path)) as client:
        rec = Recorder(client)
        finished = rec.until(lambda m: m.type == "finished")
    assert finished.complete
    demos = [m for m in rec.of_type("status") if m.phase == "demos"]
    # The bar moves with the count: 0/3, 1/3, 2/3, 3/3 (not 0% while the text counts).
    assert [m.done for m in demos][-4:] == [0, 1, 2, 3]
    assert [m.fraction for m in demos][-4:] == [0.0, 0.3333, 0.6667, 1.0]
    assert all(m.total == 3 for m in demos)
    assert demos[-4].eta_s is None and all(isinstance(m.eta_s, float) for m in demos[-3:])
    assert demos[-1].eta_s == 0.0
    for kind, count in (("train_progress", "epoch"), ("eval_progress", "done")):
        for r in (0, 1):
            messages = [m for m in rec.of_type(kind) if m.round == r]
            assert [m.done for m in messages] == [getattr(m, count) for m in messages]
            assert messages and messages[-1].done == messages[-1].total and messages[-1].fraction == 1.0
            assert all(isinstance(m.eta_s, float) and m.eta_s >= 0 for m in messages)
            assert messages[-1].eta_s == 0.0
    assert [m.total for m in rec.of_type("train_progress")] == [m.epochs for m in rec.of_type("train_progress")]
    # Each one follows its status (an app's status view must not paint over the epoch's detail).
    for i, m in enumerate(rec.messages):
        if m.type in ("train_progress", "eval_progress"):
            before = rec.messages[i - 1]
            assert before.type == "status" and before.done == m.done, (before, m)
    training = [m for m in rec.of_type("status") if m.phase == "training" and m.round == 0]
    assert [m.done for m in training] == [0, 1, 2]  # the status follows it too
    teaching = [m for m in rec.of_type("status") if m.phase == "teaching"]
    assert teaching and all(m.eta_s is None and m.total == 1 for m in teaching)


def test_a_mark_while_the_operator_is_in_control_is_refused_aloud(tmp_path):
    with EngineClient.start_new(**{**TINY, "demos": 1}, teacher="keyboard", sessions_dir=str(tmp_path)) as client:
        rec = Recorder(client)
        rec.until(lambda m: m.type == "status" and m.phase == "teaching" and m.step is not None)
        client.take_over()
        rec.status(control="operator")
        client.bad()
        warning = rec.until(lambda m: m.type == "log" and m.level == "warning")
        assert "bad mark not recorded" in warning.text and "robot's own steps" in warning.text
        client.good()
        warning = rec.until(lambda m: m.type == "log" and m.level == "warning")
        assert warning.text.startswith("good mark not recorded")
        client.release()
        rec.status(control="agent")
        client.bad()
        rec.status(feedback="bad")  # a mark on the robot's step is taken, silently
        rec.status(feedback="good")  # one press holds for the dead-man time, then lapses
        client.abort()
        rec.until(lambda m: m.type == "episode_done")
        client.quit()
        rec.until(lambda m: m.type == "finished")
    warnings = [m.text for m in rec.of_type("log") if m.level == "warning"]
    assert len(warnings) == 2
    episode = load_episode(tmp_path / os.listdir(tmp_path)[0] / "episodes" / "r01_e00000.npz", frames=False)
    agent = list(episode.feedback[episode.source == Source.AGENT])
    marked = [i for i, f in enumerate(agent) if f == Feedback.BAD]
    # one press: the steps of the 0.25 s latch at 20 Hz, one stretch
    assert 1 <= len(marked) <= 6 and marked == list(range(marked[0], marked[0] + len(marked)))
    assert Feedback.BAD not in episode.feedback[episode.source == Source.TEACHER]


def test_aia_run_shows_the_pretraining_total(tmp_path, capsys):
    flags = ["--task", "push_button", "--method", "ceil", "--rounds", "1", "--episodes-per-round", "1",
             "--demos", "2", "--eval-episodes", "1", "--workers", "1", "--pretrain-updates", "2",
             "--finetune-epochs", "1"]
    assert main(["run", *flags, "--session", str(tmp_path / "s")]) == 0
    err = capsys.readouterr().err
    assert "/None" not in err
    assert "round 0 training" in err and "2/2" in err  # 2 updates of one batch: 2 epochs
    assert "demonstrations" in err


EVENTS = {
    "demos": [{"event": "demo_saved", "index": i, "length": 5} for i in range(2)],
    "round0": [{"event": "trained", "round": 0}, {"event": "evaluated", "round": 0}],
}


def _state(*events) -> SessionState:
    return SessionState.replay([e for group in events for e in group])


def _round(r, episodes=1, trained=True, evaluated=True):
    out = [{"event": "episode_saved", "round": r, "index": k} for k in range(episodes)]
    return out + [{"event": "trained", "round": r}] * trained + [{"event": "evaluated", "round": r}] * evaluated


@pytest.mark.parametrize("events, stage", [
    ([EVENTS["demos"][:1]], "demonstrations 1/2"),
    ([EVENTS["demos"]], "pre-training"),
    ([EVENTS["demos"], EVENTS["round0"][:1]], "round 0 evaluation"),
    ([EVENTS["demos"], EVENTS["round0"]], "round 1 teaching 0/1"),
    ([EVENTS["demos"], EVENTS["round0"], _round(1, trained=False, evaluated=False)], "round 1 retraining"),
    ([EVENTS["demos"], EVENTS["round0"], _round(1), _round(2, evaluated=False)], "round 2 evaluation"),
    ([EVENTS["demos"], EVENTS["round0"], _round(1), _round(2)], "all rounds done, not closed (resume to finish)"),
    ([EVENTS["demos"], EVENTS["round0"], _round(1), _round(2), [{"event": "finished"}]], "finished"),
])
def test_session_stage_names_the_first_part_not_done(events, stage):
    spec = SessionSpec(task="push_button", method="ceil", rounds=2, episodes_per_round=1, initial_demos=2)
    assert session_stage(spec, _state(*events)) == stage


def test_session_stage_counts_the_episodes_a_stopped_evaluation_has_run():
    spec = SessionSpec(task="push_button", method="ceil", rounds=2, episodes_per_round=1, initial_demos=2,
                       eval_episodes=50)
    so_far = {0: 12, 2: 23}.get
    assert session_stage(spec, _state(EVENTS["demos"], EVENTS["round0"][:1]), lambda r: so_far(r, 0)) == \
        "round 0 evaluation 12/50"
    stopped = _state(EVENTS["demos"], EVENTS["round0"], _round(1), _round(2, evaluated=False))
    assert session_stage(spec, stopped, lambda r: so_far(r, 0)) == "round 2 evaluation 23/50"


def test_aia_sessions_says_round_2_evaluation_for_a_session_stopped_there(tmp_path, capsys):
    spec = SessionSpec(task="push_button", method="ceil", rounds=2, episodes_per_round=1, initial_demos=2)
    session = Session.create(tmp_path / "s", spec, method("ceil").as_dict(), profile("typical").as_dict())
    for event in [*EVENTS["demos"], *EVENTS["round0"], *_round(1), *_round(2, evaluated=False)]:
        session.journal.append(**event)
    assert main(["sessions", "--sessions-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "round 2 evaluation" in out and "round 3" not in out and "/50" not in out
    # A stopped evaluation's outcomes so far (aia_engine.data.partial_evaluation) are counted.
    partial = {"format": "aia-partial-evaluation/1", "evaluation": {}, "seconds": 9.0,
               "outcomes": [{"seed": 1, "success": True, "length": 9, "stages": [True]}] * 7}
    session.partial_eval_path(2).write_text(json.dumps(partial))
    assert main(["sessions", "--sessions-dir", str(tmp_path)]) == 0
    assert f"round 2 evaluation 7/{spec.eval_episodes}" in capsys.readouterr().out
    session.partial_eval_path(2).write_text("not json")
    assert main(["sessions", "--sessions-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "round 2 evaluation" in out and f"/{spec.eval_episodes}" not in out
