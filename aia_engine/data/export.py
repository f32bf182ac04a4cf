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

CSV: one row per round that has any journaled event; an empty cell is a figure not there yet.
The per-episode table goes beside it, in <name>.episodes.<suffix> (summary.episodes.csv).
Columns, in order:

    round                     0 = pre-training on the demonstrations
    status                    evaluated | trained | teaching (episodes saved, not yet trained)
    success_rate              evaluation success, 0..1
    ci95_low, ci95_high       95% Wilson interval of success_rate
    eval_episodes             evaluation episodes
    mean_length               mean evaluation episode length, steps
    stage:<name>              cumulative stage success, 0..1, one column per stage, task order
    teaching_episodes         teaching episodes saved in this round
    interventions             take-overs in this round
    interventions_per_episode
    n_cor                     correction steps (teacher commanding)
    n_neg                     agent steps marked bad
    n_pos                     agent steps left good
    idle_steps                teacher in control without commanding
    teacher_seconds           (n_cor + idle_steps) / 20 Hz
    f_cor                     n_cor / (n_pos + n_neg) over this round's episodes
    alpha                     correction weight used to retrain after this round
    train_seconds, train_epochs, train_loss, val_loss
    eval_seconds
"""

from __future__ import annotations

import csv
import html
import io
import json
import math
import re
from pathlib import Path

import numpy as np

from aia_engine import __version__
from aia_engine.data.atomic import write_bytes_atomic, write_bytes_inside
from aia_engine.data.episode import EpisodeFileError, load_episode
from aia_engine.data.episode_table import (
    TABLE_HEADER,
    TABLE_NOTE,
    episode_rows,
    render_episodes_csv,
    rounds_of,
)
from aia_engine.data.journal import read_journal
from aia_engine.data.labels import Feedback
from aia_engine.data.loss_chart import svg_loss
from aia_engine.data.loss_history import loss_history
from aia_engine.data.safe_paths import read_regular
from aia_engine.data.session import JOURNAL, Session, SessionState
from aia_engine.errors import AiaError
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
    """Steps the teacher held control without commanding: only the episode file knows them."""
    path = session.episode_path(episode["round"], episode["index"])
    try:
        return int(np.count_nonzero(load_episode(path, frames=False).feedback == Feedback.IDLE))
    except EpisodeFileError as exc:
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


# -- text helpers --------------------------------------------------------------------------


def _pct(value) -> str:
    return "–" if value is None else f"{value:.0%}"


def _num(value, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _setting(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return _num(value)


def _interval(interval) -> str:
    lo, hi = interval
    return "–" if lo is None else f"{lo:.0%}–{hi:.0%}"


def _round_label(round_: int) -> str:
    return "0 (pre-training)" if round_ == 0 else str(round_)


def _status_line(summary: dict) -> str | None:
    if summary["session"]["finished"]:
        return None
    done = ", ".join(str(r) for r in summary["session"]["rounds_evaluated"]) or "none"
    return (
        f"Unfinished session: the journal ends before the session finished. Rounds evaluated: "
        f"{done} (of 0–{summary['session']['rounds_planned']}). This export shows what is there."
    )


def _settings_rows(summary: dict) -> list[tuple[str, str]]:
    s = summary["settings"]
    versions = ", ".join(f"{k} {v}" for k, v in s["versions"].items())
    return [
        ("session", summary["session"]["name"]),
        ("directory", summary["session"]["path"]),
        ("task", s["task"]),
        ("method", _named(s["method"])),
        ("teacher", _named(s["teacher"])),
        ("seed", _setting(s["seed"])),
        ("rounds", _setting(s["rounds"])),
        ("episodes per round", _setting(s["episodes_per_round"])),
        (
            "initial demonstrations",
            f"{s['initial_demos']} ({summary['demonstrations']['steps']} steps recorded)",
        ),
        ("evaluation episodes", _setting(s["eval_episodes"])),
        ("pre-training updates", _setting(s["pretrain_updates"])),
        ("fine-tuning epochs", _setting(s["finetune_epochs"])),
        ("versions", versions),
        ("created", _setting(s["created"])),
    ]


def _named(config: dict) -> str:
    """A method's or teacher's name and description, as one line."""
    return ": ".join(str(config[k]) for k in ("name", "description") if config.get(k))


def _parameter_rows(config: dict) -> list[tuple[str, str]]:
    return [
        (key, _setting(value))
        for key, value in config.items()
        if key not in ("name", "description")
    ]


SUCCESS_HEADER = ["round", "status", "success", "95% interval", "eval episodes", "mean length"]


def _success_rows(summary: dict) -> list[list[str]]:
    return [
        [
            _round_label(r["round"]),
            r["status"],
            _pct(r["success_rate"]),
            _interval(r["interval95"]),
            _num(r["eval_episodes"]),
            _num(r["mean_length"], 1),
        ]
        for r in summary["rounds"]
    ]


def _stage_table(summary: dict) -> tuple[list[str], list[list[str]]]:
    """Table II form: stages as rows, evaluated rounds as columns, then task success."""
    rounds = [r for r in summary["rounds"] if r["status"] == "evaluated"]
    header = ["stage", *(f"round {r['round']}" for r in rounds)]
    rows = [
        [name, *(_pct(r["stage_rates"][i]) if i < len(r["stage_rates"]) else "–" for r in rounds)]
        for i, name in enumerate(summary["stage_names"])
    ]
    rows.append(["task success", *(_pct(r["success_rate"]) for r in rounds)])
    return header, rows


EFFORT_HEADER = [
    "round",
    "teaching episodes",
    "interventions",
    "interventions / episode",
    "N_cor",
    "N_neg",
    "N_pos",
    "idle steps",
    "teacher time (s)",
    "F_cor",
    "teaching success",
]


def _effort_row(label: str, e: dict) -> list[str]:
    return [
        label,
        _num(e["episodes"]),
        _num(e["interventions"]),
        _num(e["interventions_per_episode"]),
        _num(e["n_cor"]),
        _num(e["n_neg"]),
        _num(e["n_pos"]),
        _num(e["idle_steps"]),
        _num(e["teacher_seconds"], 1),
        _num(e["f_cor"], 3),
        _pct(e.get("teaching_success")),
    ]


def _effort_rows(summary: dict) -> list[list[str]]:
    rows = [
        _effort_row(_round_label(r["round"]), r["effort"])
        for r in summary["rounds"]
        if r["round"] > 0
    ]
    return [*rows, _effort_row("total", summary["total"]["effort"])]


TIMES_HEADER = ["round", "retrain (s)", "epochs", "train loss", "val loss", "alpha", "eval (s)"]


def _times_rows(summary: dict) -> list[list[str]]:
    rows = [
        [
            _round_label(r["round"]),
            _num(r["train_seconds"], 1),
            _num(r["train_epochs"]),
            _num(r["train_loss"], 4),
            _num(r["val_loss"], 4),
            _num(r["alpha"]),
            _num(r["eval_seconds"], 1),
        ]
        for r in summary["rounds"]
    ]
    total = summary["total"]
    return [
        *rows,
        ["total", _num(total["train_seconds"], 1), "", "", "", "", _num(total["eval_seconds"], 1)],
    ]


STAGE_NOTE = (
    "Cumulative: the share of evaluation episodes that reached each stage "
    "(the paper's Table II form)."
)
NOT_EVALUATED = "No round has been evaluated yet."
LOSS_NOTE = (
    "Weighted training loss per epoch, from each round's checkpoint; round 0 is pre-training on "
    "the demonstrations, each later round fine-tunes the one before. Rounds without a readable "
    "checkpoint are left out."
)
NO_LOSS = "No readable checkpoint records a training loss yet."
EFFORT_NOTE = (
    "Per round, that round's teaching episodes. N_cor: correction steps (teacher commanding); "
    "N_neg: agent steps marked bad; N_pos: agent steps left good; idle: teacher in control "
    "without commanding; teacher time = (N_cor + idle steps) / {hz} Hz; F_cor = N_cor / (N_pos + N_neg)."
)


# -- Markdown ------------------------------------------------------------------------------

# Characters that could make untrusted text into markup, links or raw HTML, or break a table
# row; an underscore only where it can start or end emphasis (not inside a word: push_button).
MD_SPECIAL = re.compile(r"[\\`*\[\]<>|&~]|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")


def _md(text) -> str:
    return MD_SPECIAL.sub(lambda m: "\\" + m.group(), visible(text))


def _md_table(header: list[str], rows: list[list[str]], numeric_from: int = 1) -> str:
    align = ["---" if i < numeric_from else "---:" for i in range(len(header))]
    lines = [header, align, *rows]
    return "\n".join(
        "| " + " | ".join(cell if line is align else _md(cell) for cell in line) + " |"
        for line in lines
    )


def render_markdown(summary: dict) -> str:
    s = summary["settings"]
    parts = [f"# Teaching session {_md(summary['session']['name'])}"]
    if note := _status_line(summary):
        parts.append(f"**{_md(note)}**")
    parts += [
        "## Settings",
        _md_table(["setting", "value"], [list(r) for r in _settings_rows(summary)], 2),
    ]
    parts += [
        f"### Method settings ({_md(s['method'].get('name', ''))})",
        _md_table(["setting", "value"], [list(r) for r in _parameter_rows(s["method"])], 2),
    ]
    parts += [
        f"### Teacher parameters ({_md(s['teacher'].get('name', ''))})",
        _md_table(["parameter", "value"], [list(r) for r in _parameter_rows(s["teacher"])], 2),
    ]
    parts.append("## Success per round")
    if summary["rounds"]:
        parts.append(_md_table(SUCCESS_HEADER, _success_rows(summary), 2))
    else:
        parts.append(NOT_EVALUATED)
    parts.append("## Stage success per round")
    if summary["session"]["rounds_evaluated"]:
        parts += [STAGE_NOTE, _md_table(*_stage_table(summary))]
    else:
        parts.append(NOT_EVALUATED)
    parts += [
        "## Human effort",
        _md_table(EFFORT_HEADER, _effort_rows(summary)),
        _md(EFFORT_NOTE.format(hz=summary["control_hz"])),
    ]
    parts.append("## Episodes")
    for title, rows in rounds_of(summary["episodes"]):
        parts += [f"### {title}", _md_table(TABLE_HEADER, rows, 2)]
    parts.append(_md(TABLE_NOTE))
    parts += ["## Retraining and evaluation time", _md_table(TIMES_HEADER, _times_rows(summary))]
    if summary["warnings"]:
        parts += ["## Warnings", "\n".join(f"- {_md(w)}" for w in summary["warnings"])]
    return "\n\n".join(parts) + "\n"


# -- HTML ----------------------------------------------------------------------------------

PALETTE = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#7f7f7f")
CSS = """
body { font: 15px/1.45 system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em;
       color: #1b1b1b; background: #fff; }
h1 { font-size: 1.6em; overflow-wrap: anywhere; }
h2 { margin-top: 1.8em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: .6em 0; }
th, td { border: 1px solid #ccc; padding: .25em .6em; vertical-align: top; overflow-wrap: anywhere; }
th { background: #f2f2f2; text-align: left; }
td.n { text-align: right; font-variant-numeric: tabular-nums; }
tr.total td { font-weight: bold; }
.warn { background: #fff3cd; border: 1px solid #e0c060; padding: .6em 1em; }
.note { color: #555; font-size: .9em; }
.charts { display: flex; flex-wrap: wrap; gap: 2em; }
figure { margin: 0; }
svg text { font: 12px system-ui, sans-serif; fill: currentColor; }
@media (prefers-color-scheme: dark) {
  body { color: #e6e6e6; background: #161616; }
  th { background: #262626; } th, td { border-color: #444; }
  .warn { background: #3a3000; border-color: #806c00; } .note { color: #aaa; }
}
"""


def _h(text) -> str:
    return html.escape(visible(text), quote=True)


def _html_table(
    header: list[str], rows: list[list[str]], numeric_from: int = 1, total_last: bool = False
) -> str:
    head = "".join(f"<th>{_h(c)}</th>" for c in header)
    body = []
    for i, row in enumerate(rows):
        cls = ' class="total"' if total_last and i == len(rows) - 1 else ""
        cells = "".join(
            f'<td class="n">{_h(c)}</td>' if j >= numeric_from else f"<td>{_h(c)}</td>"
            for j, c in enumerate(row)
        )
        body.append(f"<tr{cls}>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _svg_axes(
    width: int, height: int, left: int, top: int, plot_w: float, plot_h: float, label: str
) -> list[str]:
    parts = [
        (
            f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {height}" width="{width}" '
            f'height="{height}" role="img" aria-label="{_h(label)}"><title>{_h(label)}</title>'
        )
    ]
    for tick in (0, 0.25, 0.5, 0.75, 1.0):
        y = top + plot_h * (1 - tick)
        parts.append(
            f'<line x1="{left}" y1="{y:.1f}" x2="{left + plot_w:.1f}" y2="{y:.1f}" '
            f'stroke="currentColor" stroke-opacity="{0.6 if tick == 0 else 0.15}"/>'
        )
        parts.append(f'<text x="{left - 6}" y="{y + 4:.1f}" text-anchor="end">{tick:.0%}</text>')
    return parts


def svg_success(rounds: list[dict]) -> str:
    """Success per evaluated round: bars with 95% interval whiskers."""
    width, height, left, top, bottom = 520, 240, 48, 18, 40
    plot_w, plot_h = width - left - 12, height - top - bottom
    parts = _svg_axes(
        width, height, left, top, plot_w, plot_h, "Success per round with 95% intervals"
    )
    slot = plot_w / len(rounds)
    bar = min(48.0, slot * 0.6)
    for i, r in enumerate(rounds):
        cx, rate = left + slot * (i + 0.5), r["success_rate"]
        lo, hi = r["interval95"]
        tip = f"round {r['round']}: {_pct(rate)} (95% interval {_interval(r['interval95'])}, {r['eval_episodes']} episodes)"
        parts.append(
            f'<rect x="{cx - bar / 2:.1f}" y="{top + plot_h * (1 - rate):.1f}" width="{bar:.1f}" '
            f'height="{plot_h * rate:.1f}" fill="{PALETTE[0]}"><title>{_h(tip)}</title></rect>'
        )
        if lo is not None:
            y_lo, y_hi = top + plot_h * (1 - lo), top + plot_h * (1 - hi)
            parts.append(
                f'<path d="M{cx:.1f} {y_lo:.1f}V{y_hi:.1f}M{cx - 6:.1f} {y_lo:.1f}h12M{cx - 6:.1f} '
                f'{y_hi:.1f}h12" stroke="currentColor" stroke-width="1.5" fill="none"/>'
            )
        parts.append(
            f'<text x="{cx + bar / 2 + 3:.1f}" y="{top + plot_h * (1 - rate) + 12:.1f}">{_h(_pct(rate))}</text>'
        )
        parts.append(
            f'<text x="{cx:.1f}" y="{top + plot_h + 16}" text-anchor="middle">{r["round"]}</text>'
        )
    parts.append(
        f'<text x="{left + plot_w / 2:.1f}" y="{height - 6}" text-anchor="middle">round</text></svg>'
    )
    return "".join(parts)


def svg_stages(rounds: list[dict], stage_names: list[str]) -> str:
    """Cumulative stage success per evaluated round: one group of bars per round."""
    legend_h = 18 * len(stage_names)
    width, left, top, plot_h = 520, 48, 18, 180
    plot_w = width - left - 12
    height = top + plot_h + 40 + legend_h
    parts = _svg_axes(
        width, height, left, top, plot_w, plot_h, "Cumulative stage success per round"
    )
    slot = plot_w / len(rounds)
    bar = min(28.0, slot * 0.8 / max(1, len(stage_names)))
    for i, r in enumerate(rounds):
        start = left + slot * (i + 0.5) - bar * len(stage_names) / 2
        for j, (name, rate) in enumerate(zip(stage_names, r["stage_rates"])):
            tip = f"round {r['round']}, {name}: {_pct(rate)}"
            parts.append(
                f'<rect x="{start + j * bar:.1f}" y="{top + plot_h * (1 - rate):.1f}" width="{bar - 1:.1f}" '
                f'height="{plot_h * rate:.1f}" fill="{PALETTE[j % len(PALETTE)]}"><title>{_h(tip)}</title></rect>'
            )
        parts.append(
            f'<text x="{left + slot * (i + 0.5):.1f}" y="{top + plot_h + 16}" text-anchor="middle">'
            f"{r['round']}</text>"
        )
    y = top + plot_h + 36
    for j, name in enumerate(stage_names):
        parts.append(
            f'<rect x="{left}" y="{y + 18 * j - 10}" width="12" height="12" fill="{PALETTE[j % len(PALETTE)]}"/>'
            f'<text x="{left + 18}" y="{y + 18 * j}">{_h(name)}</text>'
        )
    parts.append("</svg>")
    return "".join(parts)


def render_html(summary: dict) -> str:
    s = summary["settings"]
    name = _h(summary["session"]["name"])
    evaluated = [r for r in summary["rounds"] if r["status"] == "evaluated"]
    body = [f"<h1>Teaching session {name}</h1>"]
    if note := _status_line(summary):
        body.append(f'<p class="warn">{_h(note)}</p>')
    body += [
        "<h2>Settings</h2>",
        _html_table(["setting", "value"], [list(r) for r in _settings_rows(summary)], 2),
    ]
    body += [
        f"<h3>Method settings ({_h(s['method'].get('name', ''))})</h3>",
        _html_table(["setting", "value"], [list(r) for r in _parameter_rows(s["method"])], 2),
        f"<h3>Teacher parameters ({_h(s['teacher'].get('name', ''))})</h3>",
        _html_table(["parameter", "value"], [list(r) for r in _parameter_rows(s["teacher"])], 2),
    ]
    body.append("<h2>Success per round</h2>")
    if evaluated:
        body.append(
            f'<div class="charts"><figure>{svg_success(evaluated)}<figcaption class="note">Success per '
            f"round; whiskers: 95% Wilson interval.</figcaption></figure><figure>"
            f'{svg_stages(evaluated, summary["stage_names"])}<figcaption class="note">Cumulative stage '
            f"success per round.</figcaption></figure></div>"
        )
    else:
        body.append(f'<p class="note">{_h(NOT_EVALUATED)}</p>')
    if summary["rounds"]:
        body.append(_html_table(SUCCESS_HEADER, _success_rows(summary), 2))
    body.append("<h2>Stage success per round</h2>")
    if evaluated:
        body += [f'<p class="note">{_h(STAGE_NOTE)}</p>', _html_table(*_stage_table(summary))]
    else:
        body.append(f'<p class="note">{_h(NOT_EVALUATED)}</p>')
    body += [
        "<h2>Human effort</h2>",
        _html_table(EFFORT_HEADER, _effort_rows(summary), total_last=True),
        f'<p class="note">{_h(EFFORT_NOTE.format(hz=summary["control_hz"]))}</p>',
    ]
    body.append("<h2>Episodes</h2>")
    for title, rows in rounds_of(summary["episodes"]):
        body += [f"<h3>{_h(title)}</h3>", _html_table(TABLE_HEADER, rows, 2)]
    body.append(f'<p class="note">{_h(TABLE_NOTE)}</p>')
    body += [
        "<h2>Retraining and evaluation time</h2>",
        _html_table(TIMES_HEADER, _times_rows(summary), total_last=True),
    ]
    body.append("<h2>Training loss</h2>")
    if summary["loss_history"]:
        body.append(
            f'<figure>{svg_loss(summary["loss_history"], PALETTE)}<figcaption class="note">'
            f"{_h(LOSS_NOTE)}</figcaption></figure>"
        )
    else:
        body.append(f'<p class="note">{_h(NO_LOSS)}</p>')
    if summary["warnings"]:
        body += [
            "<h2>Warnings</h2>",
            "<ul>" + "".join(f"<li>{_h(w)}</li>" for w in summary["warnings"]) + "</ul>",
        ]
    body.append(
        f'<p class="note">Exported by aia {_h(__version__)} from {_h(summary["session"]["path"])}.</p>'
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'\">"
        f'<meta name="viewport" content="width=device-width, initial-scale=1"><title>AIA session {name}</title>'
        f"<style>{CSS}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


# -- JSON and CSV --------------------------------------------------------------------------


def render_json(summary: dict) -> str:
    return json.dumps(summary, indent=2, allow_nan=False) + "\n"


def csv_columns(stage_names: list[str]) -> list[str]:
    return [
        "round",
        "status",
        "success_rate",
        "ci95_low",
        "ci95_high",
        "eval_episodes",
        "mean_length",
        *(f"stage:{visible(name)}" for name in stage_names),
        "teaching_episodes",
        "interventions",
        "interventions_per_episode",
        "n_cor",
        "n_neg",
        "n_pos",
        "idle_steps",
        "teacher_seconds",
        "f_cor",
        "alpha",
        "train_seconds",
        "train_epochs",
        "train_loss",
        "val_loss",
        "eval_seconds",
    ]


def render_csv(summary: dict) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    names = summary["stage_names"]
    writer.writerow(csv_columns(names))
    for r in summary["rounds"]:
        e = r["effort"]
        stages = [
            r["stage_rates"][i] if i < len(r["stage_rates"]) else None for i in range(len(names))
        ]
        values = [
            r["round"],
            r["status"],
            r["success_rate"],
            *r["interval95"],
            r["eval_episodes"],
            r["mean_length"],
            *stages,
            e["episodes"],
            e["interventions"],
            e["interventions_per_episode"],
            e["n_cor"],
            e["n_neg"],
            e["n_pos"],
            e["idle_steps"],
            e["teacher_seconds"],
            e["f_cor"],
            r["alpha"],
            r["train_seconds"],
            r["train_epochs"],
            r["train_loss"],
            r["val_loss"],
            r["eval_seconds"],
        ]
        writer.writerow(["" if v is None else v for v in values])
    return out.getvalue()


RENDERERS = {"md": render_markdown, "html": render_html, "json": render_json, "csv": render_csv}
