"""A sweep's report as Markdown, and the data its two figures are drawn from
(aia_engine.render.charts), from the aggregate of aia_engine.bench.sweep.report."""

from __future__ import annotations

from collections import defaultdict

from aia_engine.render.markdown import escape, table
from aia_engine.render.numbers import number, percent, points

TEACHING_NOTE = (
    "Means over seeds. Evaluation length: steps per evaluation episode after round 0 and after "
    "the last round (an episode that fails runs to the task's step limit). Take-overs and "
    "teaching success: per teaching episode of the last round. N_cor (correction steps) and "
    "N_neg (agent steps marked bad) over all rounds; F_cor = N_cor / (N_pos + N_neg); α: the "
    "correction weight of the last retraining."
)


def _left_aligned(header: list[str], rows: list[list[str]]) -> str:
    return table(header, rows, numeric_from=len(header))


def markdown(data: dict, stem: str, layout: dict) -> str:
    seeds = data["seeds"]
    s = data["settings"]
    lines = [f"# {escape(data['sweep'])}", ""]
    if data["description"]:
        lines += [escape(data["description"]), ""]
    c = data["cells"]
    settings = "; ".join(
        f"{k.replace('_', ' ')} {escape(str(v))}" for k, v in s.items() if v is not None
    )
    lines += [
        (
            f"{c['finished']} of {c['total']} cells finished ({escape(data['source'])}"
            + (f", run for {c['total']} of its {c['preset_total']} cells"
               if c.get("preset_total") and c["preset_total"] != c["total"] else "")
            + f"); seeds {', '.join(map(str, seeds))}. Settings: {settings}."
        ),
        "",
        ran_at(data.get("commits", {})),
        "",
        (
            f'Each figure: {data["statistic"]}; one seed gives no interval. "paper" is the published '
            "figure (RLBench in CoppeliaSim, human teachers), shown where the paper has one for the "
            "same method, demonstrations and round, with ours minus it in percentage points in "
            "brackets; for AIA (Fig. 7) and the stage tables (Table II) "
            "the paper does not say after how many rounds, so theirs sits beside our last round. "
            "Fig. 7's text quotes CEIL at 59% on push_button, which is Table I's CEIL after one "
            "round (80% after three), so Fig. 7 may show one round of teaching: read AIA's paper "
            "figure against our round 1 too (\"After each round\")."
        ),
        "",
    ]
    lines += _success_table(data)
    lines += ["", f"![success heatmap]({stem}-heatmap.svg)", ""]
    if data["aia_vs_ceil"]:
        lines += _comparison(data["aia_vs_ceil"])
    if data.get("against_aia"):
        lines += _against_aia_table(data)
    if data.get("teaching_gains"):
        lines += _gains_table(data)
    if data.get("teaching_vs_demos"):
        lines += _demonstrations_table(data)
    lines += _rounds_table(data, stem)
    lines += _lengths_table(data)
    lines += _teaching_table(data)
    if layout.get("stages"):
        lines += _stage_tables(data)
    if c["missing"]:
        lines += ["## Cells not finished", "", ", ".join(escape(m) for m in c["missing"]), ""]
    return "\n".join(lines) + "\n"


def ran_at(commits: dict[str, int]) -> str:
    """The commit(s) the finished cells were computed at, with how many each."""
    named = [f"`{c}` ({n} cell{'s' * (n != 1)})" for c, n in commits.items() if c]
    unnamed = commits.get("", 0)
    sentences = []
    if named:
        sentences.append(f"Computed at commit{'s' * (len(named) > 1)} {', '.join(named)}.")
    if unnamed:
        sentences.append(
            f"{unnamed} finished cell{'s' * (unnamed != 1)} name{'s' * (unnamed == 1)} no commit "
            "(archived without `--commit`)."
        )
    return " ".join(sentences) or "No finished cell yet."


def _success_table(data: dict) -> list[str]:
    by = {(r["task"], r["label"], r["round"]): r for r in data["rows"]}
    names = [column_name(label, k, data["columns"]) for label, k in data["columns"]]
    rows = [
        [task, *(_figure(by.get((task, label, k))) for label, k in data["columns"])]
        for task in data["tasks"]
    ]
    return ["## Success", "", _left_aligned(["task", *names], rows)]


def _figure(row: dict | None) -> str:
    if row is None:
        return "–"
    lo, hi = row["interval95"]
    spread = f" ({percent(lo)}–{percent(hi)})" if len(row["seeds"]) > 1 else " (1 seed)"
    paper = ""
    if row["paper"] is not None:  # and ours minus the paper's, in percentage points
        paper = f" · paper {row['paper']:g}% ({points(row['mean'] - row['paper'] / 100)})"
    return f"{percent(row['mean'])}{spread}{paper}"


def _clear_sign(n: int, lo: float, hi: float) -> int:
    """+1 or -1 where a paired interval over more than one seed excludes zero above or below
    it, else 0: the one rule behind every verdict of a report."""
    if n > 1 and lo > 0:
        return 1
    return -1 if n > 1 and hi < 0 else 0


def _seeds(n: int) -> str:
    return f"{n} seed{'s' if n > 1 else ''}"


def _paired_figures(c: dict, better: str, worse: str) -> tuple[list[str], str]:
    """A paired comparison's mean difference, per-seed differences and interval as table
    cells, and its verdict in words."""
    n, (lo, hi) = len(c["seeds"]), c["interval95"]
    verdict = {1: better, -1: worse}.get(_clear_sign(n, lo, hi), f"no difference to tell at {_seeds(n)}")
    figures = [
        points(c["mean_difference"]),
        ", ".join(points(d) for d in c["differences"]),
        f"{points(lo)} to {points(hi)}" if n > 1 else "–",
    ]
    return figures, verdict


def _comparison(comparisons: list[dict]) -> list[str]:
    lines = [
        "## AIA against CEIL",
        "",
        "After the last round, AIA minus CEIL in percentage points, paired by seed; the 95% "
        "t interval over seeds takes the seeds' spread as at least their own sampling error over "
        "their evaluation episodes, so seeds that agree by chance do not make a confident verdict:",
        "",
    ]
    for c in comparisons:
        diff, (lo, hi) = c["mean_difference"], c["interval95"]
        n = len(c["seeds"])
        by_seed = ", ".join(points(d) for d in c["differences"])
        spread = f" (95% interval {points(lo)} to {points(hi)}; by seed {by_seed})" if n > 1 else ""
        verdict = {1: "AIA is better than CEIL here", -1: "AIA is worse than CEIL here"}.get(
            _clear_sign(n, lo, hi),
            f"AIA is ahead, but not clearly at {_seeds(n)}" if diff > 0 else "AIA does not beat CEIL here",
        )
        lines.append(
            f"- {escape(c['task'])}: AIA {percent(c['a_mean'])}, CEIL {percent(c['b_mean'])}: "
            f"{points(diff)}{spread} over {_seeds(n)}; {verdict}."
        )
    return lines + [""]


def _against_aia_table(data: dict) -> list[str]:
    """Each alternative against AIA's own setting: what an ablation figure asks."""
    tasks, labels = data["tasks"], data["labels"]
    reference = data["against_aia"][0]["b"]
    rows = []
    for c in sorted(data["against_aia"], key=lambda c: (tasks.index(c["task"]), labels.index(c["a"]))):
        figures, verdict = _paired_figures(c, "better than AIA's setting", "worse than AIA's setting")
        rows.append([c["task"], c["a"], percent(c["a_mean"]), percent(c["b_mean"]), *figures, verdict])
    return [
        "## Against AIA's own setting",
        "",
        f"After the last round, each variant minus {escape(reference)} (AIA's own setting: the "
        "same configuration as `aia`, and AIA's own results), in percentage points, "
        "paired by seed, with the interval as above: for an ablation, whether the paper's "
        "choice beats the alternatives it was picked from; for the teachers, what a more or "
        "less skilled teacher changes against the typical one.",
        "",
        table(
            ["task", "variant", "success", reference, "difference", "by seed", "95% interval", "verdict"],
            rows, 2,
        ),
        "",
    ]


def _gains_table(data: dict) -> list[str]:
    """Whether teaching beat not teaching: an operator's first question, which a success table
    answers only by comparing columns by eye."""
    tasks, labels = data["tasks"], data["labels"]
    rows = []
    for g in sorted(data["teaching_gains"], key=lambda g: (tasks.index(g["task"]), labels.index(g["label"]))):
        figures, verdict = _paired_figures(g, "better than not teaching", "worse than not teaching")
        rows.append([g["task"], g["label"], percent(g["round_0"]), percent(g["last_round"]), *figures, verdict])
    return [
        "## What teaching added",
        "",
        "Each teaching method's success after its last round minus its round 0 (BC on the same "
        "demonstrations, standardised as the method standardises them), in percentage points, "
        "paired by seed, with the interval as above: whether an operator who taught got a better "
        "policy than one who did not.",
        "",
        table(["task", "method", "round 0", "last round", "change", "by seed", "95% interval", "verdict"], rows, 2),
        "",
    ]


def _demonstrations_table(data: dict) -> list[str]:
    """Teaching on few demonstrations against BC on many, beside the same difference in the
    paper's figures: the claim Table I makes."""
    tasks, labels = data["tasks"], data["labels"]
    paper = {(r["task"], r["label"]): r["paper"] for r in data["rows"] if r["final"]}
    rows = []
    comparisons = sorted(
        data["teaching_vs_demos"],
        key=lambda c: (tasks.index(c["task"]), labels.index(c["a"]), labels.index(c["b"])),
    )
    for c in comparisons:
        figures, verdict = _paired_figures(
            c, "teaching beat more demonstrations", "more demonstrations beat teaching"
        )
        theirs = paper.get((c["task"], c["a"])), paper.get((c["task"], c["b"]))
        rows.append([
            c["task"], f"{c['a']} ({c['a_demos']}) − {c['b']}",
            percent(c["a_mean"]), percent(c["b_mean"]), *figures,
            points((theirs[0] - theirs[1]) / 100) if None not in theirs else "–", verdict,
        ])
    return [
        "## Teaching against more demonstrations",
        "",
        "Each teaching method's success after its last round, on the demonstrations it was given, "
        "minus BC's on more demonstrations, in percentage points, paired by seed, with the interval "
        "as above: whether the teaching was worth more than recording the extra demonstrations. "
        '"paper" is the same difference in the published figures.',
        "",
        table(
            ["task", "compared", "taught", "BC", "difference", "by seed", "95% interval", "paper", "verdict"],
            rows, 2,
        ),
        "",
    ]


def _rounds_table(data: dict, stem: str) -> list[str]:
    teaching = [r for r in data["rows"] if r["method"] != "bc"]
    if not teaching:
        return []
    rounds = sorted({r["round"] for r in teaching})
    by = {(r["task"], r["label"], r["round"]): r for r in teaching}
    rows = [
        [task, label, *(_figure(by.get((task, label, k))) for k in rounds)]
        for task in data["tasks"]
        for label in data["labels"]
        if any((task, label, k) in by for k in rounds)
    ]
    return [
        "## After each round",
        "",
        "Round 0 is BC on the demonstrations, standardised as the method standardises its data; methods that "
        "standardise alike share one round 0 per seed (CEIL's is BC's).",
        "",
        f"![success after each round]({stem}-rounds.svg)",
        "",
        _left_aligned(["task", "method", *(f"round {k}" for k in rounds)], rows),
        "",
    ]


def _lengths_table(data: dict) -> list[str]:
    """Evaluation episode lengths per method and round: a policy that crawls shows here first
    (a success rate says nothing of it)."""
    rounds = sorted({r["round"] for r in data["rows"]})
    by = {(r["task"], r["label"], r["round"]): r for r in data["rows"]}
    rows = []
    for task in data["tasks"]:
        for label in data["labels"]:
            if not any((task, label, k) in by for k in rounds):
                continue
            rows.append([task, label, *(number(by[task, label, k]["mean_length"], 0) if (task, label, k) in by
                                        else "–" for k in rounds)])
    if not rows:
        return []
    return [
        "## Evaluation episode length",
        "",
        "Mean control steps of the evaluation episodes (20 Hz; every task stops at 300), the mean "
        "over seeds of each seed's mean.",
        "",
        _left_aligned(["task", "method", *(f"round {k}" for k in rounds)], rows),
        "",
    ]


def _teaching_table(data: dict) -> list[str]:
    finals = [r for r in data["rows"] if r["final"] and r["teaching"]]
    if not finals:
        return []
    start = {(r["task"], r["label"]): r for r in data["rows"] if r["round"] == 0}
    header = [
        "task",
        "method",
        "evaluation length",
        "take-overs",
        "N_cor",
        "N_neg",
        "F_cor",
        "α",
        "teaching success",
    ]
    rows = []
    for r in finals:
        t = r["teaching"]
        first = start.get((r["task"], r["label"]), {}).get("mean_length")
        rows.append(
            [
                r["task"],
                r["label"],
                f"{number(first, 0)} → {number(r['mean_length'], 0)}",
                number(r["interventions_per_episode"], 1),
                number(t["n_cor"], 0),
                number(t["n_neg"], 0),
                number(t["f_cor"], 2),
                number(t["alpha"], 2),
                percent(t["teaching_success"]),
            ]
        )
    return ["## How the teaching went", "", escape(TEACHING_NOTE), "", _left_aligned(header, rows), ""]


def _stage_tables(data: dict) -> list[str]:
    lines = [
        "## Cumulative stage success (Table II form)",
        "",
        (
            "After each method's last round; an episode counts for a stage only if it reached every "
            "stage before it, in order. So the last stage can sit below the task's success: an "
            "episode that succeeds without passing a stage's check (say, grasping without first "
            "hovering aligned above the object) is a success but counts for no stage after the one "
            "it missed."
        ),
        "",
    ]
    finals = [r for r in data["rows"] if r["final"]]
    for task in data["tasks"]:
        rows = [r for r in finals if r["task"] == task]
        if not rows:
            continue
        with_paper = [r for r in rows if r["paper_stages"]]
        header = ["stage", *(r["label"] for r in rows), *(f"{r['label']} (paper)" for r in with_paper)]
        cells = []
        for i, stage in enumerate(rows[0]["stage_names"]):
            ours = []
            for r in rows:
                lo, hi = r["stage_intervals"][i]
                spread = f" ({percent(lo)}–{percent(hi)})" if len(r["seeds"]) > 1 else ""
                ours.append(f"{percent(r['stage_means'][i])}{spread}")
            theirs = [
                f"{r['paper_stages'][i][1]:g}%" if i < len(r["paper_stages"]) else "–"
                for r in with_paper
            ]
            cells.append([stage, *ours, *theirs])
        lines += [f"### {escape(task)}", "", _left_aligned(header, cells), ""]
    return lines


# -- the figures' data -----------------------------------------------------------------------


def heatmap_data(data: dict) -> tuple:
    """(title, tasks, column names, {(task, column): (mean, paper)}) for ``heatmap_svg``."""
    by = {(r["task"], r["label"], r["round"]): r for r in data["rows"]}
    names = [column_name(label, round_, data["columns"]) for label, round_ in data["columns"]]
    cells = {}
    for task in data["tasks"]:
        for (label, round_), name in zip(data["columns"], names):
            row = by.get((task, label, round_))
            if row:
                cells[(task, name)] = (row["mean"], row["paper"])
    title = f"{data['sweep']}: success (%), mean over seeds (the paper's in brackets)"
    return title, data["tasks"], names, cells


def curve_data(data: dict) -> tuple:
    """(title, tasks, {task: {label: [(round, mean, lo, hi, paper)]}}) for ``curves_svg``."""
    series: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for r in data["rows"]:
        series[r["task"]][r["label"]].append((r["round"], r["mean"], *r["interval95"], r["paper"]))
    title = (
        f"{data['sweep']}: success after each round, mean over seeds, 95% interval; hollow: paper"
    )
    return title, data["tasks"], data["labels"], {t: dict(v) for t, v in series.items()}


def column_name(label: str, round_: int, columns: list) -> str:
    rounds_of_label = [k for lab, k in columns if lab == label]
    return f"{label} r{round_}" if len(rounds_of_label) > 1 else label
