"""Export a teaching session as Markdown, HTML, JSON or CSV, from its directory alone.

``summarise_session`` reads session.json, journal.jsonl, evals/round_NN.json and the feedback
labels of the teaching episodes (for idle steps, which the journal does not count) and returns
one JSON-ready dict; every format renders that dict. Nothing here imports torch or pybullet, so
the terminal app can export without the simulator.

Round 0 is pre-training on the demonstrations; rounds 1..N are teaching rounds. An unfinished
session exports the rounds it has, marked as such. Human effort per round counts that round's
teaching episodes only; teacher time is (correction + idle steps) / 20 Hz, the time the teacher
held control.

Every format also has the per-episode table (aia_engine.data.episode_table), and HTML the
training loss per epoch of each round (read from the checkpoints, aia_engine.data.loss_history).
How each format draws the summary, and the CSV columns: aia_engine.render.session. The CSV export
writes the per-episode table beside the rounds' file, in <name>.episodes.<suffix>
(summary.episodes.csv).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from aia_engine.data.atomic import write_bytes_atomic, write_bytes_inside
from aia_engine.data.episode import EpisodeFileError
from aia_engine.data.episode_table import episode_rows, idle_steps
from aia_engine.data.journal import read_journal
from aia_engine.data.loss_history import loss_history
from aia_engine.data.safe_paths import read_regular
from aia_engine.data.session import JOURNAL, Session, SessionState
from aia_engine.errors import AiaError
from aia_engine.render.session import (
    render_csv,
    render_episodes_csv,
    render_html,
    render_json,
    render_markdown,
)
from aia_engine.text import visible

FORMATS = ("md", "html", "json", "csv")
EXPORT_SCHEMA = 1
CONTROL_HZ = 20  # the control rate of aia_engine.sim.world, not imported: it pulls in pybullet
EFFORT_KEYS = ("episodes", "successes", "interventions", "n_cor", "n_neg", "n_pos", "idle_steps")


def _count(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _rate(value) -> bool:
    return _number(value) and 0 <= value <= 1


def _rates(value) -> bool:
    return isinstance(value, list) and all(map(_rate, value))


def _interval95(value) -> bool:
    return _rates(value) and len(value) == 2


def _flag(value) -> bool:
    return isinstance(value, bool)


# What each journal event needs for a summary; other fields are optional.
REQUIRED = {
    "demo_saved": {"index": _count, "length": _count},
    "episode_saved": {
        "round": _count,
        "index": _count,
        "success": _flag,
        "length": _count,
        "interventions": _count,
        "n_pos": _count,
        "n_neg": _count,
        "n_cor": _count,
    },
    "trained": {"round": _count, "seconds": _number},
    "evaluated": {
        "round": _count,
        "success_rate": _rate,
        "interval95": _interval95,
        "stage_rates": _rates,
    },
}


class ExportError(AiaError):
    pass


# -- the summary ---------------------------------------------------------------------------


def summarise_session(session_path: Path) -> dict:
    """Everything an export shows, as plain JSON data."""
    session = Session.open(Path(session_path), check_names=False)  # shown, not used: no simulator
    journal = read_journal(session.path / JOURNAL)
    _check_events(session.path / JOURNAL, journal.events)
    state = SessionState.replay(journal.events)
    spec, description = session.spec, session.description
    method = description.get("method") if isinstance(description.get("method"), dict) else {}
    teacher = description.get("teacher") if isinstance(description.get("teacher"), dict) else {}
    warnings = []
    if journal.torn_tail:
        warnings.append(
            f"the journal ends in a torn line ({len(journal.torn_tail)} bytes), left out"
        )

    evals = {r: _eval_record(session, r, warnings) for r in state.evaluated}
    rounds = []
    for r in sorted({*state.trained, *state.evaluated, *(r for r, _ in state.episodes)}):
        episodes = [e for (er, _), e in sorted(state.episodes.items()) if er == r]
        rounds.append(
            _round(
                session,
                r,
                episodes,
                state.trained.get(r),
                state.evaluated.get(r),
                evals.get(r, {}),
                warnings,
            )
        )
    planned = spec.rounds if method.get("protocol") != "none" else 0
    return {
        "export_schema": EXPORT_SCHEMA,
        "session": {
            "name": spec.name or session.path.name,
            "path": str(session.path),
            "finished": state.finished,
            "rounds_planned": planned,
            "rounds_evaluated": sorted(state.evaluated),
        },
        "settings": {
            "task": spec.task,
            "method": method or {"name": spec.method},
            "teacher": teacher or {"name": spec.teacher},
            "seed": spec.seed,
            "rounds": spec.rounds,
            "episodes_per_round": spec.episodes_per_round,
            "initial_demos": spec.initial_demos,
            "eval_episodes": spec.eval_episodes,
            "eval_workers": spec.eval_workers,
            "pretrain_updates": spec.pretrain_updates,
            "finetune_epochs": spec.finetune_epochs,
            "versions": description.get("versions", {}),
            "created": description.get("created"),
        },
        "control_hz": CONTROL_HZ,
        "stage_names": _stage_names(evals, rounds),
        "demonstrations": {
            "count": len(state.demos),
            "steps": sum(d["length"] for d in state.demos.values()),
        },
        "rounds": rounds,
        "total": _total(rounds),
        "episodes": episode_rows(session, state),
        "loss_history": loss_history(session, sorted(state.trained)),
        "warnings": warnings,
    }


def _check_events(journal: Path, events: list[dict]) -> None:
    for line, event in enumerate(events, start=1):
        for key, valid in REQUIRED.get(event["event"], {}).items():
            if not valid(event.get(key)):
                raise ExportError(
                    f"{journal}: line {line} ({event['event']!r} event) has no valid {key!r}; "
                    "the journal is damaged"
                )


def _eval_record(session: Session, round_: int, warnings: list[str]) -> dict:
    """The evaluation file's extras (stage names, episode count); the journal has the rest."""
    path = session.eval_path(round_)
    try:
        record = json.loads(read_regular(path))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        warnings.append(
            f"{path.relative_to(session.path)} is unreadable ({type(exc).__name__}); "
            "its stage names and episode count are not shown"
        )
        return {}
    return record if isinstance(record, dict) else {}


def _stage_names(evals: dict[int, dict], rounds: list[dict]) -> list[str]:
    for record in evals.values():
        names = record.get("stage_names")
        if isinstance(names, list) and all(isinstance(n, str) for n in names):
            return names
    count = max((len(r["stage_rates"]) for r in rounds if r["stage_rates"]), default=0)
    return [f"stage {i + 1}" for i in range(count)]


def _round(
    session: Session,
    round_: int,
    episodes: list[dict],
    trained: dict | None,
    evaluated: dict | None,
    eval_record: dict,
    warnings: list[str],
) -> dict:
    status = "evaluated" if evaluated else "trained" if trained else "teaching"
    return {
        "round": round_,
        "status": status,
        "success_rate": evaluated["success_rate"] if evaluated else None,
        "interval95": list(evaluated["interval95"]) if evaluated else [None, None],
        "eval_episodes": _optional(eval_record, "episodes", _count)
        or (session.spec.eval_episodes if evaluated else None),
        "stage_rates": list(evaluated["stage_rates"]) if evaluated else [],
        "mean_length": _optional(evaluated, "mean_length"),
        "eval_seconds": _optional(evaluated, "seconds"),
        "train_seconds": _optional(trained, "seconds"),
        "train_epochs": _optional(trained, "epochs", _count),
        "train_loss": _optional(trained, "train_loss"),
        "val_loss": _optional(trained, "val_loss"),
        "alpha": _optional(trained, "alpha"),
        "effort": _effort(
            {
                "episodes": len(episodes),
                "successes": sum(e["success"] for e in episodes),
                "interventions": sum(e["interventions"] for e in episodes),
                "n_cor": sum(e["n_cor"] for e in episodes),
                "n_neg": sum(e["n_neg"] for e in episodes),
                "n_pos": sum(e["n_pos"] for e in episodes),
                "idle_steps": sum(_idle_steps(session, e, warnings) for e in episodes),
            }
        ),
    }


def _optional(event: dict | None, key: str, valid=_number):
    """An optional figure of an event; a missing or invalid one (a diverged loss) is None."""
    value = (event or {}).get(key)
    return value if valid(value) else None


def _idle_steps(session: Session, episode: dict, warnings: list[str]) -> int:
    """An episode's idle steps for teacher time; an unreadable file counts none, with a warning."""
    try:
        return idle_steps(session, episode["round"], episode["index"])
    except EpisodeFileError as exc:
        path = session.episode_path(episode["round"], episode["index"])
        warnings.append(
            f"{path.relative_to(session.path)} is unreadable ({exc.problem}); "
            "its idle steps are not counted in teacher time"
        )
        return 0


def _effort(counts: dict) -> dict:
    episodes, autonomous = counts["episodes"], counts["n_pos"] + counts["n_neg"]
    return {
        **counts,
        "teaching_success": counts["successes"] / episodes if episodes else None,
        "interventions_per_episode": counts["interventions"] / episodes if episodes else None,
        "teacher_steps": counts["n_cor"] + counts["idle_steps"],
        "teacher_seconds": (counts["n_cor"] + counts["idle_steps"]) / CONTROL_HZ,
        "f_cor": counts["n_cor"] / autonomous if autonomous else None,
    }


def _total(rounds: list[dict]) -> dict:
    effort = _effort({k: sum(r["effort"][k] for r in rounds) for k in EFFORT_KEYS})
    return {
        "effort": effort,
        "train_seconds": sum((r["train_seconds"] or 0 for r in rounds), 0.0),
        "eval_seconds": sum((r["eval_seconds"] or 0 for r in rounds), 0.0),
    }


# -- writing -------------------------------------------------------------------------------


def export_session(session_path: Path, fmt: str, out_path: Path | None = None) -> Path:
    """Write the session's summary in ``fmt``; returns the file written.

    ``out_path`` defaults to SESSION/export/summary.<fmt>; an existing directory gets
    <session directory name>.<fmt> inside it.
    """
    return _export(Path(session_path), fmt, out_path)[0]


def export_command(session: str | Path, fmt: str, out: str | Path | None = None) -> str:
    """`aia export`: write the file; returns what to print (plain text: print it without markup)."""
    path, summary = _export(Path(session), fmt, Path(out) if out else None)
    rounds = ", ".join(str(r) for r in summary["session"]["rounds_evaluated"]) or "none"
    state = "finished" if summary["session"]["finished"] else "unfinished, exported what it has"
    also = f" and {episodes_csv_path(path)}" if fmt == "csv" else ""
    return visible(f"wrote {path}{also} ({fmt}; rounds evaluated: {rounds}; session {state})")


def episodes_csv_path(csv_path: Path) -> Path:
    """Where the CSV export puts its per-episode table: beside the rounds' file."""
    return csv_path.with_name(f"{csv_path.stem}.episodes{csv_path.suffix}")


def _export(session_path: Path, fmt: str, out_path: Path | None) -> tuple[Path, dict]:
    if fmt not in RENDERERS:
        raise ExportError(f"unknown export format {fmt!r}; valid formats: {', '.join(FORMATS)}")
    summary = summarise_session(session_path)
    if out_path is None:
        out = session_path / "export" / f"summary.{fmt}"
    else:
        out = Path(out_path)
        if out.is_dir():
            out = out / f"{session_path.resolve().name}.{fmt}"
        elif not out.parent.is_dir():
            raise ExportError(f"cannot write {out}: directory {out.parent} does not exist")
    try:
        if out_path is None:  # export/ is made with its first file, never through a link
            write_bytes_inside(session_path, out.relative_to(session_path), RENDERERS[fmt](summary).encode())
        else:
            write_bytes_atomic(out, RENDERERS[fmt](summary).encode())
        if fmt == "csv":
            write_bytes_atomic(
                episodes_csv_path(out), render_episodes_csv(summary["episodes"]).encode(),
                inside=session_path if out_path is None else None,
            )
    except OSError as exc:
        raise ExportError(
            f"cannot write {out} ({exc.strerror or exc}); choose another path with --out"
        ) from None
    return out, summary


RENDERERS = {"md": render_markdown, "html": render_html, "json": render_json, "csv": render_csv}
