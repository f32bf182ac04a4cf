"""What a session's journal says about a round: the figures `aia run` prints and exports use."""

from __future__ import annotations

import numpy as np

from aia_engine.data.session import Session
from aia_engine.tasks.registry import task_class


def round_record(session: Session, round_: int) -> dict:
    state = session.state()
    evaluated = state.evaluated[round_]
    trained = state.trained.get(round_, {})
    episodes = [e for (r, _), e in state.episodes.items() if r == round_]
    cumulative = [e for (r, _), e in state.episodes.items() if r <= round_]
    counts = {k: sum(e[k] for e in cumulative) for k in ("n_pos", "n_neg", "n_cor")}
    autonomous = counts["n_pos"] + counts["n_neg"]
    return {
        "round": round_,
        "success_rate": evaluated["success_rate"],
        "interval95": evaluated["interval95"],
        "eval_episodes": session.spec.eval_episodes,
        "stage_names": list(task_class(session.spec.task).stage_names),
        "stage_rates": evaluated["stage_rates"],
        "mean_length": evaluated["mean_length"],
        "counts": counts,
        "f_cor": counts["n_cor"] / autonomous if autonomous else None,
        "alpha": trained.get("alpha", 1.0),
        "interventions_per_episode": float(np.mean([e["interventions"] for e in episodes])) if episodes else 0.0,
        "teaching_success": float(np.mean([e["success"] for e in episodes])) if episodes else None,
        "train_seconds": trained.get("seconds", 0.0),
        "eval_seconds": evaluated.get("seconds", 0.0),
    }
