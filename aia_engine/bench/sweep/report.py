"""The report of a sweep: success per task and method over seeds, per round, per stage, beside
the paper's figures; Markdown, the JSON behind it, and SVG figures that GitHub shows (drawn by
aia_engine.render.sweep and aia_engine.render.charts).

The unit of replication is the seed: each seed is a whole teaching run (its own
demonstrations, teaching episodes and evaluation scenes) and gives one success rate per round,
over that round's evaluation episodes. A table cell is the mean of those rates over seeds with
the 95% Student-t interval of the mean (its spread no smaller than the seeds' own sampling
error over their evaluation episodes, clipped to 0-100%; one seed gives no interval). AIA
against CEIL is the paired difference over the seeds both have, with its t interval (floored
the same way, by the error of a difference of two rates); what teaching
added is each teaching method's last round minus its round 0, paired the same way.
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from aia_engine.bench.sweep.config import SETTINGS, cell_id
from aia_engine.bench.sweep.paper import paper_stages, paper_success
from aia_engine.bench.sweep.store import SweepStore
from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.render.charts import curves_svg, heatmap_svg
from aia_engine.render.sweep import curve_data, heatmap_data, markdown
from aia_engine.stats import clipped_interval, paired_interval, rate_difference_se

STATISTIC = (
    "mean over seeds of each seed's success rate over its evaluation episodes; 95% Student-t "
    "interval of that mean over seeds, its spread at least the seeds' own sampling error over "
    "their evaluation episodes, clipped to 0-100%"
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
        episodes = [r["eval_episodes"] for _, r in entries]
        mean, lo, hi = clipped_interval(rates, episodes)
        stage_stats = [
            clipped_interval(list(v), episodes) for v in zip(*(r["stage_rates"] for _, r in entries))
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
            "preset_total": page.manifest.get("preset_cells"),
            "finished": len(page.results),
            "missing": [c["id"] for c in cells if c["id"] not in page.results],
        },
        "settings": common_settings(cells),
        "commits": commit_counts(page.results.values()),
        "seeds": sorted({c["seed"] for c in cells}),
        "tasks": tasks,
        "labels": order,
        "columns": main_columns(
            rows, order, page.manifest.get("report", {}).get("columns", "final")
        ),
        "rows": rows,
        "aia_vs_ceil": compare_labels(page, labels, "aia", "ceil"),
        "against_aia": against_aia_setting(page, labels, order),
        "teaching_gains": teaching_gains(page, labels),
        "teaching_vs_demos": teaching_against_demonstrations(page, labels),
    }


def commit_counts(results) -> dict[str, int]:
    """Finished cells per commit of the code that computed them, most first (ties in the cells'
    order); ``""`` counts those whose result names none (archived without ``--commit``)."""
    counts: dict[str, int] = {}
    for result in results:
        commit = result.get("commit") or ""
        counts[commit] = counts.get(commit, 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: -kv[1]))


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
    finals: dict[tuple[str, str], dict[int, dict]] = defaultdict(dict)
    for c in page.manifest["cells"]:
        result = page.results.get(c["id"])
        if result is not None and labels[c["id"]] in (a, b):
            finals[(c["task"], labels[c["id"]])][c["seed"]] = result["rounds"][-1]
    out = []
    for task in dict.fromkeys(c["task"] for c in page.manifest["cells"]):
        seeds = sorted(set(finals.get((task, a), {})) & set(finals.get((task, b), {})))
        if not seeds:
            continue
        pairs = [(finals[(task, a)][s], finals[(task, b)][s]) for s in seeds]
        diffs, mean, lo, hi = _paired(pairs)
        out.append(
            {
                "task": task,
                "a": a,
                "b": b,
                "seeds": seeds,
                "differences": diffs,
                "mean_difference": mean,
                "interval95": [lo, hi],
                "a_mean": sum(x["success_rate"] for x, _ in pairs) / len(seeds),
                "b_mean": sum(y["success_rate"] for _, y in pairs) / len(seeds),
            }
        )
    return out


def aia_setting_label(page: Page, labels: dict[str, str]) -> str | None:
    """The label whose cells are AIA's own setting under another name: ``aia-trunc-10`` in
    Fig. 6b, whose results the sweep copied from ``aia`` cells (as ``same_configuration_as``
    records), or ``aia (teacher typical)`` in the teacher comparison, whose cells are AIA's
    own (``task/aia/sSEED``, no setting overridden) labelled by the setting that varies beside
    them. ``None`` where no label is (AIA under its own name, as in Table II and Fig. 7)."""
    for c in page.manifest["cells"]:
        source = (page.results.get(c["id"]) or {}).get("same_configuration_as", "")
        own = c["id"] == cell_id(c["task"], "aia", c["seed"])
        if labels[c["id"]] != "aia" and (own or source.split("/")[1:2] == ["aia"]):
            return labels[c["id"]]
    return None


def against_aia_setting(page: Page, labels: dict[str, str], order: list[str]) -> list[dict]:
    """Per task, each other label after its last round minus AIA's own setting, paired by seed:
    an ablation's question, whether the paper's choice beats the alternatives it was picked
    from."""
    reference = aia_setting_label(page, labels)
    if reference is None:
        return []
    return [
        comparison
        for label in order
        if label != reference
        for comparison in compare_labels(page, labels, label, reference)
    ]


def _paired(pairs: list[tuple[dict, dict]]) -> tuple[list[float], float, float, float]:
    """Per-seed differences of two evaluation records' success rates, their mean and interval
    (``paired_interval``: no narrower than the evaluations' own sampling error)."""
    diffs = [x["success_rate"] - y["success_rate"] for x, y in pairs]
    errors = [
        rate_difference_se(x["success_rate"], x["eval_episodes"], y["success_rate"], y["eval_episodes"])
        for x, y in pairs
    ]
    return (diffs, *paired_interval(diffs, errors))


def teaching_gains(page: Page, labels: dict[str, str]) -> list[dict]:
    """Per task and teaching method, the last round's success minus round 0's (BC on the same
    demonstrations), paired by seed: whether teaching left the policy better than not teaching."""
    records: dict[tuple[str, str], dict[int, tuple[dict, dict]]] = defaultdict(dict)
    for c in page.manifest["cells"]:
        result = page.results.get(c["id"])
        if result is not None and len(result["rounds"]) > 1:
            records[(c["task"], labels[c["id"]])][c["seed"]] = (result["rounds"][-1], result["rounds"][0])
    out = []
    for (task, label), by_seed in records.items():
        seeds = sorted(by_seed)
        pairs = [by_seed[s] for s in seeds]
        diffs, mean, lo, hi = _paired(pairs)
        out.append(
            {
                "task": task,
                "label": label,
                "seeds": seeds,
                "round_0": sum(first["success_rate"] for _, first in pairs) / len(seeds),
                "last_round": sum(last["success_rate"] for last, _ in pairs) / len(seeds),
                "differences": diffs,
                "mean_difference": mean,
                "interval95": [lo, hi],
            }
        )
    return out


def teaching_against_demonstrations(page: Page, labels: dict[str, str]) -> list[dict]:
    """Per task, each teaching method after its last round minus BC on more demonstrations than
    the method was given, paired by seed: whether the teaching was worth more than recording the
    extra demonstrations (Table I's question)."""
    finished = [c for c in page.manifest["cells"] if c["id"] in page.results]
    taught = {labels[c["id"]]: c["settings"]["demos"] for c in finished if c["method"] != "bc"}
    cloned = {labels[c["id"]]: c["settings"]["demos"] for c in finished if c["method"] == "bc"}
    return [
        {**comparison, "a_demos": demos, "b_demos": more}
        for label, demos in taught.items()
        for bc, more in cloned.items()
        if more > demos
        for comparison in compare_labels(page, labels, label, bc)
    ]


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
