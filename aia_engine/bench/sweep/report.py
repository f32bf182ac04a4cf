"""The report of a sweep: success per task and method over seeds, per round, per stage, beside
the paper's figures; Markdown, the JSON behind it, and SVG figures that GitHub shows.

The unit of replication is the seed: each seed is a whole teaching run (its own
demonstrations, teaching episodes and evaluation scenes) and gives one success rate per round,
over that round's evaluation episodes. A table cell is the mean of those rates over seeds with
the 95% Student-t interval of the mean (clipped to 0-100%; one seed gives no interval). AIA
against CEIL is the paired difference over the seeds both have, with its t interval.
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from aia_engine.bench.sweep.config import SETTINGS
from aia_engine.bench.sweep.paper import paper_stages, paper_success
from aia_engine.bench.sweep.store import SweepStore
from aia_engine.bench.sweep.svg import curves_svg, heatmap_svg
from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.stats import clipped_interval, mean_interval

STATISTIC = (
    "mean over seeds of each seed's success rate over its evaluation episodes; 95% Student-t "
    "interval of that mean over seeds, clipped to 0-100%"
)


@dataclass
class Page:
    """One sweep's manifest and the results found for its cells."""

    manifest: dict
    results: dict[str, dict]  # cell id -> result

    @property
    def name(self) -> str:
        return self.manifest["name"]


def collect_pages(sweep_dirs: list[Path], names: list[str] | None = None) -> list[Page]:
    """Every sweep run into ``sweep_dirs`` (or those in ``names``), cells merged by sweep name."""
    stores = [SweepStore(Path(d)) for d in sweep_dirs]
    manifests: dict[str, dict] = {}
    for store in stores:
        for m in store.manifests():
            if names and m["name"] not in names:
                continue
            known = manifests.setdefault(m["name"], {**m, "cells": []})
            seen = {c["id"] for c in known["cells"]}
            known["cells"] += [c for c in m["cells"] if c["id"] not in seen]
    pages = []
    for manifest in manifests.values():
        results = {}
        for cell in manifest["cells"]:
            found = next((r for s in stores if (r := s.result(cell["id"])) is not None), None)
            if found is not None:
                results[cell["id"]] = found
        pages.append(Page(manifest, results))
    return pages


# -- aggregation (pure) --------------------------------------------------------------------


def cell_labels(cells: list[dict]) -> dict[str, str]:
    """A column name per cell: the method, BC as ``bc-N``, plus any setting that varies
    among the cells of that method (``aia (teacher novice)``)."""
    by_method: dict[str, list[dict]] = defaultdict(list)
    for c in cells:
        by_method[c["method"]].append(c)
    labels = {}
    for method, group in by_method.items():
        keys = [k for k in SETTINGS if len({json.dumps(c["settings"].get(k)) for c in group}) > 1]
        for c in group:
            s = c["settings"]
            stem = f"bc-{s['demos']}" if method == "bc" else method
            extra = [
                f"{k.replace('_', ' ')} {s[k]}"
                for k in keys
                if not (method == "bc" and k == "demos")
            ]
            labels[c["id"]] = f"{stem} ({', '.join(extra)})" if extra else stem
    return labels


def aggregate(page: Page, paper: dict | None) -> dict:
    """Rows per (task, label, round), the AIA-CEIL comparisons, and the layout, as JSON data."""
    cells = page.manifest["cells"]
    labels = cell_labels(cells)
    tasks = list(dict.fromkeys(c["task"] for c in cells))
    order = list(dict.fromkeys(labels[c["id"]] for c in cells))
    groups: dict[tuple[str, str, int], list[tuple[int, dict]]] = defaultdict(list)
    meta = {}
    for c in cells:
        result = page.results.get(c["id"])
        if result is None:
            continue
        label = labels[c["id"]]
        meta[(c["task"], label)] = (c["method"], c["settings"]["demos"])
        for record in result["rounds"]:
            groups[(c["task"], label, record["round"])].append((c["seed"], record))
    final = defaultdict(int)
    for task, label, round_ in groups:
        final[(task, label)] = max(final[(task, label)], round_)
    rows = []
    for (task, label, round_), entries in sorted(
        groups.items(), key=lambda kv: (tasks.index(kv[0][0]), order.index(kv[0][1]), kv[0][2])
    ):
        method, demos = meta[(task, label)]
        entries.sort(key=lambda e: e[0])
        rates = [r["success_rate"] for _, r in entries]
        mean, lo, hi = clipped_interval(rates)
        stage_stats = [
            clipped_interval(list(v)) for v in zip(*(r["stage_rates"] for _, r in entries))
        ]
        is_final = round_ == final[(task, label)]
        rows.append(
            {
                "task": task,
                "label": label,
                "method": method,
                "demos": demos,
                "round": round_,
                "final": is_final,
                "seeds": [s for s, _ in entries],
                "success_rates": rates,
                "mean": mean,
                "interval95": [lo, hi],
                "eval_episodes": sorted({r["eval_episodes"] for _, r in entries}),
                "stage_names": entries[0][1]["stage_names"],
                "stage_means": [m for m, _, _ in stage_stats],
                "stage_intervals": [[lo_, hi_] for _, lo_, hi_ in stage_stats],
                "interventions_per_episode": _mean_of(
                    r.get("interventions_per_episode") for _, r in entries if round_ > 0
                ),
                "teaching": teaching_means([r for _, r in entries]) if round_ > 0 else None,
                "mean_length": _mean_of(r.get("mean_length") for _, r in entries),
                "paper": paper_success(paper, task, method, demos, round_, is_final),
                "paper_stages": paper_stages(paper, task, method, demos) if is_final else None,
            }
        )
    return {
        "sweep": page.name,
        "description": page.manifest.get("description", ""),
        "source": page.manifest.get("source", ""),
        "statistic": STATISTIC,
        "cells": {
            "total": len(cells),
            "preset_total": preset_size(page.manifest.get("source", "")),
            "finished": len(page.results),
            "missing": [c["id"] for c in cells if c["id"] not in page.results],
        },
        "settings": common_settings(cells),
        "seeds": sorted({c["seed"] for c in cells}),
        "tasks": tasks,
        "labels": order,
        "columns": main_columns(
            rows, order, page.manifest.get("report", {}).get("columns", "final")
        ),
        "rows": rows,
        "aia_vs_ceil": compare_labels(page, labels, "aia", "ceil"),
    }


def common_settings(cells: list[dict]) -> dict:
    """Each setting's value when all the cells that use it agree; else ``"varies"``."""
    out = {}
    for key in SETTINGS:
        values = {json.dumps(c["settings"][key]) for c in cells if key in c["settings"]}
        out[key] = json.loads(values.pop()) if len(values) == 1 else ("varies" if values else None)
    return out


def main_columns(rows: list[dict], order: list[str], layout: str) -> list[list]:
    """[label, round] pairs: each label after its last round, or (``rounds``) after every
    teaching round, BC after round 0."""
    rounds: dict[str, set[int]] = defaultdict(set)
    finals: dict[str, int] = {}
    for r in rows:
        rounds[r["label"]].add(r["round"])
        if r["final"]:
            finals[r["label"]] = max(finals.get(r["label"], 0), r["round"])
    columns = []
    for label in order:
        if label not in finals:
            continue
        if layout == "rounds" and finals[label] > 0:
            columns += [[label, k] for k in sorted(rounds[label]) if k > 0]
        else:
            columns.append([label, finals[label]])
    return columns


def compare_labels(page: Page, labels: dict[str, str], a: str, b: str) -> list[dict]:
    """Per task, label ``a`` minus label ``b`` after their last rounds, paired by seed."""
    finals: dict[tuple[str, str], dict[int, float]] = defaultdict(dict)
    for c in page.manifest["cells"]:
        result = page.results.get(c["id"])
        if result is not None and labels[c["id"]] in (a, b):
            finals[(c["task"], labels[c["id"]])][c["seed"]] = result["rounds"][-1]["success_rate"]
    out = []
    for task in dict.fromkeys(c["task"] for c in page.manifest["cells"]):
        seeds = sorted(set(finals.get((task, a), {})) & set(finals.get((task, b), {})))
        if not seeds:
            continue
        diffs = [finals[(task, a)][s] - finals[(task, b)][s] for s in seeds]
        mean, lo, hi = mean_interval(diffs)
        out.append(
            {
                "task": task,
                "a": a,
                "b": b,
                "seeds": seeds,
                "differences": diffs,
                "mean_difference": mean,
                "interval95": [lo, hi],
                "a_mean": sum(finals[(task, a)][s] for s in seeds) / len(seeds),
                "b_mean": sum(finals[(task, b)][s] for s in seeds) / len(seeds),
            }
        )
    return out


def teaching_means(records: list[dict]) -> dict:
    """Means over seeds of how a round's teaching went: what explains a method's figure."""
    counts = [r.get("counts") or {} for r in records]
    return {
        "n_cor": _mean_of(c.get("n_cor") for c in counts),
        "n_neg": _mean_of(c.get("n_neg") for c in counts),
        "f_cor": _mean_of(r.get("f_cor") for r in records),
        "alpha": _mean_of(r.get("alpha") for r in records),
        "teaching_success": _mean_of(r.get("teaching_success") for r in records),
    }


def _mean_of(values) -> float | None:
    values = [v for v in values if v is not None]
    return sum(values) / len(values) if values else None


# -- writing -------------------------------------------------------------------------------


def write_report(pages: list[Page], out: Path, paper: dict | None) -> list[Path]:
    """``NAME.md``, ``NAME.json``, ``NAME-heatmap.svg`` and ``NAME-rounds.svg`` per sweep."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for page in pages:
        data = aggregate(page, paper)
        stem = file_stem(page.name)
        files = {
            f"{stem}.json": json.dumps(data, indent=2) + "\n",
            f"{stem}-heatmap.svg": heatmap_svg(*heatmap_data(data)),
            f"{stem}-rounds.svg": curves_svg(*curve_data(data)),
            f"{stem}.md": markdown(data, stem, page.manifest.get("report", {})),
        }
        for name, text in files.items():
            write_bytes_atomic(out / name, text.encode())
            written.append(out / name)
    return written


def file_stem(name: str) -> str:
    """A file name for sweep ``name`` that cannot be the results directory's own README."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip(".-") or "sweep"
    return f"sweep-{stem}" if stem.lower() == "readme" else stem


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


def preset_size(source: str) -> int | None:
    """How many cells the whole preset has, so a run limited to some tasks or seeds says so."""
    from aia_engine.bench.sweep.config import SweepConfigError, load_sweep

    if not source.startswith("preset "):
        return None
    try:
        return len(load_sweep(source.removeprefix("preset ")).cells)
    except SweepConfigError:
        return None


def markdown(data: dict, stem: str, layout: dict) -> str:
    seeds = data["seeds"]
    s = data["settings"]
    lines = [f"# {md(data['sweep'])}", ""]
    if data["description"]:
        lines += [md(data["description"]), ""]
    c = data["cells"]
    settings = "; ".join(
        f"{k.replace('_', ' ')} {md(str(v))}" for k, v in s.items() if v is not None
    )
    lines += [
        (
            f"{c['finished']} of {c['total']} cells finished ({md(data['source'])}"
            + (f", run for {c['total']} of its {c['preset_total']} cells"
               if c.get("preset_total") and c["preset_total"] != c["total"] else "")
            + f"); seeds {', '.join(map(str, seeds))}. Settings: {settings}."
        ),
        "",
        (
            f'Each figure: {STATISTIC}; one seed gives no interval. "paper" is the published '
            "figure (RLBench in CoppeliaSim, human teachers), shown where the paper has one for the "
            "same method, demonstrations and round; for AIA (Fig. 7) and the stage tables (Table II) "
            "the paper does not say after how many rounds, so theirs sits beside our last round."
        ),
        "",
    ]
    lines += _success_table(data)
    lines += ["", f"![success heatmap]({stem}-heatmap.svg)", ""]
    if data["aia_vs_ceil"]:
        lines += _comparison(data["aia_vs_ceil"])
    lines += _rounds_table(data, stem)
    lines += _teaching_table(data)
    if layout.get("stages"):
        lines += _stage_tables(data)
    if c["missing"]:
        lines += ["## Cells not finished", "", ", ".join(md(m) for m in c["missing"]), ""]
    return "\n".join(lines) + "\n"


def _success_table(data: dict) -> list[str]:
    by = {(r["task"], r["label"], r["round"]): r for r in data["rows"]}
    names = [column_name(label, k, data["columns"]) for label, k in data["columns"]]
    lines = [
        "## Success",
        "",
        "| task | " + " | ".join(md(n) for n in names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for task in data["tasks"]:
        cells = [_figure(by.get((task, label, k))) for label, k in data["columns"]]
        lines.append(f"| {md(task)} | " + " | ".join(cells) + " |")
    return lines


def _figure(row: dict | None) -> str:
    if row is None:
        return "–"
    lo, hi = row["interval95"]
    spread = f" ({_pct(lo)}–{_pct(hi)})" if len(row["seeds"]) > 1 else " (1 seed)"
    paper = f" · paper {row['paper']:g}%" if row["paper"] is not None else ""
    return f"{_pct(row['mean'])}{spread}{paper}"


def _comparison(comparisons: list[dict]) -> list[str]:
    lines = [
        "## AIA against CEIL",
        "",
        "After the last round, AIA minus CEIL in percentage points, paired by seed:",
        "",
    ]
    for c in comparisons:
        diff, (lo, hi) = c["mean_difference"], c["interval95"]
        n = len(c["seeds"])
        spread = f" (95% interval {_points(lo)} to {_points(hi)})" if n > 1 else ""
        if n > 1 and lo > 0:
            verdict = "AIA is better than CEIL here"
        elif n > 1 and hi < 0:
            verdict = "AIA is worse than CEIL here"
        elif diff > 0:
            verdict = f"AIA is ahead, but not clearly at {n} seed{'s' if n > 1 else ''}"
        else:
            verdict = "AIA does not beat CEIL here"
        lines.append(
            f"- {md(c['task'])}: AIA {_pct(c['a_mean'])}, CEIL {_pct(c['b_mean'])}: "
            f"{_points(diff)}{spread} over {n} seed{'s' if n > 1 else ''}; {verdict}."
        )
    return lines + [""]


def _rounds_table(data: dict, stem: str) -> list[str]:
    teaching = [r for r in data["rows"] if r["method"] != "bc"]
    if not teaching:
        return []
    rounds = sorted({r["round"] for r in teaching})
    lines = [
        "## After each round",
        "",
        "Round 0 is BC on the demonstrations, the same for every method of a seed.",
        "",
        f"![success after each round]({stem}-rounds.svg)",
        "",
        "| task | method | " + " | ".join(f"round {k}" for k in rounds) + " |",
        "|---|---|" + "---|" * len(rounds),
    ]
    by = {(r["task"], r["label"], r["round"]): r for r in teaching}
    for task in data["tasks"]:
        for label in data["labels"]:
            if not any((task, label, k) in by for k in rounds):
                continue
            figures = " | ".join(_figure(by.get((task, label, k))) for k in rounds)
            lines.append(f"| {md(task)} | {md(label)} | {figures} |")
    return lines + [""]


def _teaching_table(data: dict) -> list[str]:
    finals = [r for r in data["rows"] if r["final"] and r["teaching"]]
    if not finals:
        return []
    start = {(r["task"], r["label"]): r for r in data["rows"] if r["round"] == 0}
    lines = [
        "## How the teaching went",
        "",
        (
            "Means over seeds. Evaluation length: steps per evaluation episode after round 0 and "
            "after the last round (an episode that fails runs to the task's step limit). "
            "Take-overs and teaching success: per teaching episode of the last round. N\\_cor "
            "(correction steps) and N\\_neg (agent steps marked bad) over all rounds; F\\_cor = "
            "N\\_cor / (N\\_pos + N\\_neg); α: the correction weight of the last retraining."
        ),
        "",
        "| task | method | evaluation length | take-overs | N\\_cor | N\\_neg | F\\_cor | α "
        "| teaching success |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in finals:
        t = r["teaching"]
        first = start.get((r["task"], r["label"]), {}).get("mean_length")
        length = f"{_num(first, 0)} → {_num(r['mean_length'], 0)}"
        success = _pct(t["teaching_success"]) if t["teaching_success"] is not None else "–"
        lines.append(
            f"| {md(r['task'])} | {md(r['label'])} | {length} | "
            f"{_num(r['interventions_per_episode'], 1)} | {_num(t['n_cor'], 0)} | "
            f"{_num(t['n_neg'], 0)} | {_num(t['f_cor'], 2)} | {_num(t['alpha'], 2)} | {success} |"
        )
    return lines + [""]


def _num(x: float | None, digits: int) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _stage_tables(data: dict) -> list[str]:
    lines = [
        "## Cumulative stage success (Table II form)",
        "",
        (
            "After each method's last round; an episode counts for a stage only if it reached every "
            "stage before it, in order."
        ),
        "",
    ]
    finals = [r for r in data["rows"] if r["final"]]
    for task in data["tasks"]:
        rows = [r for r in finals if r["task"] == task]
        if not rows:
            continue
        with_paper = [r for r in rows if r["paper_stages"]]
        header = [md(r["label"]) for r in rows] + [f"{md(r['label'])} (paper)" for r in with_paper]
        lines += [
            f"### {md(task)}",
            "",
            "| stage | " + " | ".join(header) + " |",
            "|---|" + "---|" * len(header),
        ]
        for i, stage in enumerate(rows[0]["stage_names"]):
            ours = []
            for r in rows:
                lo, hi = r["stage_intervals"][i]
                spread = f" ({_pct(lo)}–{_pct(hi)})" if len(r["seeds"]) > 1 else ""
                ours.append(f"{_pct(r['stage_means'][i])}{spread}")
            theirs = [
                f"{r['paper_stages'][i][1]:g}%" if i < len(r["paper_stages"]) else "–"
                for r in with_paper
            ]
            lines.append(f"| {md(stage)} | " + " | ".join(ours + theirs) + " |")
        lines.append("")
    return lines


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def _points(x: float) -> str:
    return f"{100 * x:+.0f}"


_MD_SPECIAL = re.compile(r"([\\`*_\[\]<>|~&])")


def md(text: str) -> str:
    """Text as Markdown shows it literally: no emphasis, links, HTML or broken table cells."""
    return _MD_SPECIAL.sub(r"\\\1", str(text))
