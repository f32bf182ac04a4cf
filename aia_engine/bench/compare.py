"""A comparison table from any finished sessions (`aia run`): success per round for each task,
method and seed. A sweep's report (bench/sweep/report.py) does the same for a sweep's cells,
with figures; this is for sessions run by hand.

Round 0 of every session is BC on its N demonstrations, standardised as the method standardises
its data: a baseline's round 0 (CEILing's padding, as BC's) is the BC-N baseline of its seed
(labelled ``bc-N``); any other method's round 0 is its own (labelled with the method). Means over seeds carry a 95% t interval; the
paper's figures sit beside ours where it has them (bench/sweep/paper.py).
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from aia_engine.bench.sweep.paper import paper_success
from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.export import summarise_session
from aia_engine.render.markdown import table as markdown_table
from aia_engine.render.numbers import interval, percent
from aia_engine.stats import clipped_interval
from aia_engine.teach.methods import methods, round0_method


def compare_sessions(sessions: list[Path], paper: dict | None) -> dict:
    """Rows per (task, method, round), one value per seed: sessions of one seed that share
    round 0 (as a sweep's cells do) count it once."""
    cells: dict[tuple[str, str, int], dict[int, tuple[float, int]]] = defaultdict(dict)
    meta: dict[tuple[str, str, int], tuple[str, int, bool]] = {}
    for path in sessions:
        summary = summarise_session(path)
        s = summary["settings"]
        task, method = s["task"], s["method"]["name"] if isinstance(s["method"], dict) else s["method"]
        for r in summary["rounds"]:
            if r.get("success_rate") is None:
                continue
            is_bc = r["round"] == 0 and _round0_is_bc(method)
            label = f"bc-{s['initial_demos']}" if is_bc else method
            key = (task, label, r["round"])
            cells[key].setdefault(s["seed"], (r["success_rate"], r["eval_episodes"]))
            base_method = "bc" if is_bc else method
            meta[key] = (base_method, s["initial_demos"], r["round"] == s["rounds"])
    rows = []
    for (task, method, round_), by_seed in sorted(cells.items()):
        values, episodes = zip(*(by_seed[seed] for seed in sorted(by_seed)))
        values = list(values)
        mean, lo, hi = clipped_interval(values, episodes)
        base_method, demos, final = meta[(task, method, round_)]
        rows.append({"task": task, "method": method, "round": round_, "seeds": len(values),
                     "success_rates": values, "mean": mean, "interval95": [lo, hi],
                     "paper": paper_success(paper, task, base_method, demos, round_, final)})
    return {"sessions": [str(p) for p in sessions], "rows": rows}


def _round0_is_bc(method: str) -> bool:
    return method not in methods() or round0_method(method) == "bc"


def write_comparison(result: dict, markdown: Path, note: str = "") -> None:
    lines = ["# First comparison: BC-20, CEIL and AIA", ""]
    if note:
        lines += [note, ""]
    header = ["task", "method", "round", "seeds", "success (mean, 95% interval)", "per seed", "paper"]
    rows = []
    for r in result["rows"]:
        per_seed = ", ".join(percent(v) for v in r["success_rates"])
        paper = f"{r['paper']}%" if r["paper"] is not None else "–"
        label = f"{r['method'].upper()} (round 0)" if r["method"].startswith("bc-") else r["method"]
        success = f"{percent(r['mean'])} ({interval(r['interval95'])})"
        rows.append([r["task"], label, str(r["round"]), str(r["seeds"]), success, per_seed, paper])
    lines.append(markdown_table(header, rows, numeric_from=len(header)))
    write_bytes_atomic(markdown, ("\n".join(lines) + "\n").encode())
    write_bytes_atomic(markdown.with_suffix(".json"), (json.dumps(result, indent=2) + "\n").encode())
