"""A session's export as each format draws it, from the summary (aia_engine.data.export).

Markdown and HTML show the same tables (their cells made once, here, as text); HTML adds the
figures (aia_engine.render.charts). JSON is the summary itself.

CSV: one row per round that has any journaled event; an empty cell is a figure not there yet.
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

The per-episode table (rows: aia_engine.data.episode_table) goes beside it as its own CSV, with
the columns of ``EPISODE_COLUMNS``; Markdown and HTML show it one table per round.
"""

from __future__ import annotations

import json

from aia_engine import __version__
from aia_engine.data.episode_table import EPISODE_COLUMNS
from aia_engine.render import html, markdown
from aia_engine.render.charts import svg_loss, svg_stages, svg_success
from aia_engine.render.csv import table as csv_table
from aia_engine.render.document import Block, Bullets, Figures, Heading, Paragraph, Table
from aia_engine.render.numbers import interval, number, percent, setting
from aia_engine.text import visible

# -- the tables' cells -----------------------------------------------------------------------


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
        ("seed", setting(s["seed"])),
        ("rounds", setting(s["rounds"])),
        ("episodes per round", setting(s["episodes_per_round"])),
        (
            "initial demonstrations",
            f"{s['initial_demos']} ({summary['demonstrations']['steps']} steps recorded)",
        ),
        ("evaluation episodes", setting(s["eval_episodes"])),
        ("pre-training updates", setting(s["pretrain_updates"])),
        ("fine-tuning epochs", setting(s["finetune_epochs"])),
        ("versions", versions),
        ("created", setting(s["created"])),
    ]


def _named(config: dict) -> str:
    """A method's or teacher's name and description, as one line."""
    return ": ".join(str(config[k]) for k in ("name", "description") if config.get(k))


def _parameter_rows(config: dict) -> list[tuple[str, str]]:
    return [
        (key, setting(value))
        for key, value in config.items()
        if key not in ("name", "description")
    ]


SUCCESS_HEADER = ["round", "status", "success", "95% interval", "eval episodes", "mean length"]


def _success_rows(summary: dict) -> list[list[str]]:
    return [
        [
            _round_label(r["round"]),
            r["status"],
            percent(r["success_rate"]),
            interval(r["interval95"]),
            number(r["eval_episodes"]),
            number(r["mean_length"], 1),
        ]
        for r in summary["rounds"]
    ]


def _stage_table(summary: dict) -> tuple[list[str], list[list[str]]]:
    """Table II form: stages as rows, evaluated rounds as columns, then task success."""
    rounds = [r for r in summary["rounds"] if r["status"] == "evaluated"]
    header = ["stage", *(f"round {r['round']}" for r in rounds)]
    rows = [
        [name, *(percent(r["stage_rates"][i]) if i < len(r["stage_rates"]) else "–" for r in rounds)]
        for i, name in enumerate(summary["stage_names"])
    ]
    rows.append(["task success", *(percent(r["success_rate"]) for r in rounds)])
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
        number(e["episodes"]),
        number(e["interventions"]),
        number(e["interventions_per_episode"]),
        number(e["n_cor"]),
        number(e["n_neg"]),
        number(e["n_pos"]),
        number(e["idle_steps"]),
        number(e["teacher_seconds"], 1),
        number(e["f_cor"], 3),
        percent(e.get("teaching_success")),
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
            number(r["train_seconds"], 1),
            number(r["train_epochs"]),
            number(r["train_loss"], 4),
            number(r["val_loss"], 4),
            number(r["alpha"]),
            number(r["eval_seconds"], 1),
        ]
        for r in summary["rounds"]
    ]
    total = summary["total"]
    return [
        *rows,
        ["total", number(total["train_seconds"], 1), "", "", "", "", number(total["eval_seconds"], 1)],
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



# -- the document ---------------------------------------------------------------------------


def _blocks(summary: dict, page: bool) -> list[Block]:
    """The export's sections, in order; the HTML ``page`` adds its figures, the training loss
    and where it was exported from."""
    s = summary["settings"]
    evaluated = [r for r in summary["rounds"] if r["status"] == "evaluated"]
    blocks: list[Block] = [Heading(1, f"Teaching session {summary['session']['name']}")]
    if note := _status_line(summary):
        blocks.append(Paragraph(note, warning=True))
    blocks += [
        Heading(2, "Settings"),
        Table(["setting", "value"], [list(r) for r in _settings_rows(summary)], 2),
        Heading(3, f"Method settings ({s['method'].get('name', '')})"),
        Table(["setting", "value"], [list(r) for r in _parameter_rows(s["method"])], 2),
        Heading(3, f"Teacher parameters ({s['teacher'].get('name', '')})"),
        Table(["parameter", "value"], [list(r) for r in _parameter_rows(s["teacher"])], 2),
        Heading(2, "Success per round"),
    ]
    if page:
        blocks.append(
            Figures(
                [
                    (svg_success(evaluated), "Success per round; whiskers: 95% Wilson interval."),
                    (svg_stages(evaluated, summary["stage_names"]), "Cumulative stage success per round."),
                ]
            )
            if evaluated
            else Paragraph(NOT_EVALUATED)
        )
    if summary["rounds"]:
        blocks.append(Table(SUCCESS_HEADER, _success_rows(summary), 2))
    elif not page:
        blocks.append(Paragraph(NOT_EVALUATED))
    blocks.append(Heading(2, "Stage success per round"))
    if evaluated:
        blocks += [Paragraph(STAGE_NOTE), Table(*_stage_table(summary))]
    else:
        blocks.append(Paragraph(NOT_EVALUATED))
    blocks += [
        Heading(2, "Human effort"),
        Table(EFFORT_HEADER, _effort_rows(summary), total_last=True),
        Paragraph(EFFORT_NOTE.format(hz=summary["control_hz"])),
        Heading(2, "Episodes"),
    ]
    for title, rows in rounds_of(summary["episodes"]):
        blocks += [Heading(3, title), Table(TABLE_HEADER, rows, 2)]
    blocks += [
        Paragraph(TABLE_NOTE),
        Heading(2, "Retraining and evaluation time"),
        Table(TIMES_HEADER, _times_rows(summary), total_last=True),
    ]
    if page:
        blocks.append(Heading(2, "Training loss"))
        if summary["loss_history"]:
            blocks.append(Figures([(svg_loss(summary["loss_history"]), LOSS_NOTE)]))
        else:
            blocks.append(Paragraph(NO_LOSS))
    if summary["warnings"]:
        blocks += [Heading(2, "Warnings"), Bullets(summary["warnings"])]
    if page:
        blocks.append(Paragraph(f"Exported by aia {__version__} from {summary['session']['path']}."))
    return blocks


def render_markdown(summary: dict) -> str:
    return markdown.document(_blocks(summary, page=False))


# -- HTML ----------------------------------------------------------------------------------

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


def render_html(summary: dict) -> str:
    name = html.escape(summary["session"]["name"])
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'\">"
        f'<meta name="viewport" content="width=device-width, initial-scale=1"><title>AIA session {name}</title>'
        f"<style>{CSS}</style></head><body>\n" + html.document(_blocks(summary, page=True)) + "\n</body></html>\n"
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
    """One row per round that has any journaled event."""
    names = summary["stage_names"]
    return csv_table(csv_columns(names), (_csv_row(r, len(names)) for r in summary["rounds"]))


def _csv_row(r: dict, stages: int) -> list:
    e = r["effort"]
    return [
        r["round"],
        r["status"],
        r["success_rate"],
        *r["interval95"],
        r["eval_episodes"],
        r["mean_length"],
        *(r["stage_rates"][i] if i < len(r["stage_rates"]) else None for i in range(stages)),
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


# -- the per-episode table -------------------------------------------------------------------


def render_episodes_csv(rows: list[dict]) -> str:
    """The table as CSV; an empty cell is a figure that could not be read."""
    return csv_table(EPISODE_COLUMNS, ([row[c] for c in EPISODE_COLUMNS] for row in rows))


# (header, row key) per column of the Markdown and HTML table.
TABLE_COLUMNS = (
    ("episode", "episode"),
    ("control", "control"),
    ("teacher steps", "teacher_steps"),
    ("take-overs", "takeovers"),
    ("correction steps", "correction_steps"),
    ("marked good", "marked_good"),
    ("marked bad", "marked_bad"),
    ("idle steps", "idle_steps"),
    ("success", "success"),
    ("length", "length"),
)
TABLE_HEADER = [header for header, _ in TABLE_COLUMNS]
TABLE_NOTE = (
    "Control: who acted (agent + teacher: the teacher took over at least once). Marked good and "
    "marked bad count agent steps (N_pos, N_neg); correction steps are the teacher's commands "
    "(N_cor); idle: the teacher held control without commanding."
)


def rounds_of(rows: list[dict]) -> list[tuple[str, list[list[str]]]]:
    """The table split by round, as (title, text cells) pairs, for Markdown and HTML."""
    titles: dict[int, str] = {}
    cells: dict[int, list[list[str]]] = {}
    for row in rows:
        r = row["round"]
        titles.setdefault(r, "Demonstrations (round 0)" if row["kind"] == "demonstration" else f"Round {r}")
        cells.setdefault(r, []).append(_cells(row))
    return [(titles[r], cells[r]) for r in sorted(cells)]


def _cells(row: dict) -> list[str]:
    return [number(row[key]) for _, key in TABLE_COLUMNS]
