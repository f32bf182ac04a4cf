"""The live figures of the episode in flight, for the engine's statuses."""

from __future__ import annotations

from aia_engine.data.labels import Feedback, Source
from aia_engine.protocol import Counts
from aia_engine.teach.methods import method
from aia_engine.teach.processing import FeedbackCounts, alpha_for


class EpisodeView:
    """The live figures of the episode in flight: labels so far, counts and alpha with it."""

    def __init__(self, round_: int, index: int, method, base, demo_steps: int) -> None:
        self.round, self.index = round_, index
        self.method, self.base, self.demo_steps = method, base, demo_steps
        self.counts = [0, 0, 0]  # this episode's n_pos, n_neg, n_cor
        self.last_step: dict = {}

    @classmethod
    def start(cls, session, round_: int, index: int) -> "EpisodeView":
        state = session.state()
        saved = state.episodes.values()
        base = FeedbackCounts(*(sum(e[k] for e in saved) for k in ("n_pos", "n_neg", "n_cor")))
        demo_steps = sum(e.get("length", 0) for e in state.demos.values())
        return cls(round_, index, method(session.spec.method), base, demo_steps)

    @classmethod
    def session_figures(cls, session) -> dict:
        """The session's counts and alpha with no episode in flight (between episodes, and
        before the first one of a resumed session), for statuses that carry no episode."""
        view = cls.start(session, 0, 0)
        return {"counts": Counts(**view.base.as_dict()),
                "alpha": alpha_for(view.method, view.base, view.demo_steps)}

    def add(self, record, applied_move: int | None) -> None:
        source, feedback = Source(record.source), Feedback(record.feedback)
        if source == Source.AGENT and feedback in (Feedback.GOOD, Feedback.BAD):
            self.counts[int(feedback == Feedback.BAD)] += 1
        if feedback == Feedback.CORRECTION:
            self.counts[2] += 1
        self.last_step = {
            "step": record.step, "source": source.name.lower(), "feedback": feedback.name.lower(),
            "control": "operator" if source == Source.TEACHER else "agent",
            "interventions": record.interventions,
            "stages": [bool(s) for s in record.result.stages],
            "success": bool(record.result.success), "applied_move": applied_move,
            "gripper": float(record.result.action[7]),  # so a take-over keeps the agent's grip
        }

    def status(self) -> dict:
        total = self.base + FeedbackCounts(*self.counts)
        return {
            "episode": self.index, **self.last_step,
            "episode_counts": Counts(*self.counts),
            "counts": Counts(**total.as_dict()), "alpha": alpha_for(self.method, total, self.demo_steps),
        }
