"""An evaluation stopped part-way: the outcomes of its first episodes, kept so that a resumed
session goes on from the next episode instead of evaluating from episode 0 again.

``evals/round_NN.partial.json`` holds what identifies the evaluation (the checkpoint's SHA-256,
the task, the episode count, the session seed that fixes each episode's scene, and how many
episodes are kept for review at which stride) and the outcomes so far, a prefix in episode
order, with the seconds they took. It is rewritten atomically after each episode, so a kill
leaves the last complete version; it is removed before the evaluation's journal event.

Episode ``i``'s outcome depends only on the checkpoint and its seed (the policy draws no random
numbers, and each episode resets its scene), so outcomes kept from before a stop are the ones
an uninterrupted evaluation would have had. A file written for anything else, or one that does
not read as this format, is ignored by name and the evaluation starts from episode 0.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from aia_engine import limits
from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.safe_paths import NotRegularFileError, read_regular

FORMAT = "aia-partial-evaluation/1"


def checkpoint_digest(path: Path) -> str:
    return hashlib.sha256(read_regular(path)).hexdigest()


@dataclass
class PartialEvaluation:
    """What identifies one evaluation (``identity``), and the outcomes of its first episodes."""

    path: Path
    identity: dict
    stage_count: int
    outcomes: list[dict] = field(default_factory=list)  # dicts of EpisodeOutcome fields, in index order
    seconds: float = 0.0

    @property
    def done(self) -> int:
        return len(self.outcomes)

    def add(self, outcome: dict, seconds: float) -> None:
        """Record the next episode's outcome and rewrite the file."""
        self.outcomes.append(outcome)
        self.seconds += seconds
        data = {"format": FORMAT, "evaluation": self.identity, "seconds": round(self.seconds, 3),
                "outcomes": self.outcomes}
        write_bytes_atomic(self.path, (json.dumps(data) + "\n").encode())

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)


def episodes_so_far(path: Path) -> int:
    """How many episodes the partial evaluation at ``path`` holds, for a listing (0 where there is
    none or it does not read as one); not checked against a checkpoint, as ``load_partial`` is."""
    try:
        data = json.loads(read_regular(path))
    except (OSError, NotRegularFileError, UnicodeDecodeError, json.JSONDecodeError):
        return 0
    ok = isinstance(data, dict) and data.get("format") == FORMAT and isinstance(data.get("outcomes"), list)
    return len(data["outcomes"]) if ok else 0


def load_partial(path: Path, identity: dict, seeds: list[int], stage_count: int) -> tuple[PartialEvaluation, str | None]:
    """The partial evaluation at ``path`` if it is one of this evaluation (``identity``, whose
    episode ``i`` runs on ``seeds[i]``), else an empty one and why the file was ignored (None
    when there was no file)."""
    empty = PartialEvaluation(path, identity, stage_count)
    try:
        data = json.loads(read_regular(path))
    except FileNotFoundError:
        return empty, None
    except NotRegularFileError as exc:
        return empty, f"{path.name} is {exc.kind}, not a file the studio wrote"
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return empty, f"{path.name} cannot be read ({exc})"
    problem = _problem(data, identity, seeds, stage_count)
    if problem:
        return empty, f"{path.name}: {problem}"
    return PartialEvaluation(path, identity, stage_count, list(data["outcomes"]), float(data["seconds"])), None


def _problem(data, identity: dict, seeds: list[int], stage_count: int) -> str | None:
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        return f"not a partial evaluation ({FORMAT})"
    if data.get("evaluation") != identity:
        return "written for another evaluation (another checkpoint or other settings)"
    seconds, outcomes = data.get("seconds"), data.get("outcomes")
    if not isinstance(seconds, (int, float)) or isinstance(seconds, bool) or not 0 <= seconds < 1e9:
        return "its seconds are not a duration"
    if not isinstance(outcomes, list) or len(outcomes) > len(seeds):
        return f"its outcomes are not a list of at most {len(seeds)}"
    for i, outcome in enumerate(outcomes):
        if not _is_outcome(outcome, seeds[i], stage_count):
            return f"outcome {i} is not the outcome of an episode on seed {seeds[i]}"
    return None


def _is_outcome(outcome, seed: int, stage_count: int) -> bool:
    return (
        isinstance(outcome, dict)
        and set(outcome) == {"seed", "success", "length", "stages"}
        and outcome["seed"] == seed and type(outcome["seed"]) is int
        and type(outcome["success"]) is bool
        and type(outcome["length"]) is int and 1 <= outcome["length"] <= limits.MAX_EPISODE_STEPS
        and isinstance(outcome["stages"], list) and len(outcome["stages"]) == stage_count
        and all(type(s) is bool for s in outcome["stages"])
    )
