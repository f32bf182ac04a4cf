"""A comparison table from finished sessions: success per round for each task, method and seed.

Round 0 of every session is BC on its N demonstrations, so a CEIL or AIA session also gives the
BC-N baseline of its seed (labelled ``bc-N``). Means over seeds carry a 95% t interval; the paper's figures sit
beside ours where it quotes them (Table I for BC-20 and CEIL by rounds, Fig. 7's text for AIA).
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.export import summarise_session
from aia_engine.stats import mean_interval


def paper_figure(paper: dict | None, task: str, method: str, round_: int) -> float | None:
    if not paper:
        return None
    table = paper.get("table_I_baselines", {})
    row, columns = table.get(task), table.get("columns", [])
    bc_column = method.replace("-", "_")  # bc-20 -> the paper's bc_20
    if row and method.startswith("bc-") and bc_column in columns:
        return row[columns.index(bc_column)]
    key = {1: "ceil_1_iter", 2: "ceil_2_iters", 3: "ceil_3_iters"}.get(round_)
    if row and method == "ceil" and key in columns:
        return row[columns.index(key)]
    if method == "aia" and round_ == 3:
        return paper.get("figure_7_overall_quoted_in_text", {}).get(task, {}).get("aia")
    return None


def compare_sessions(sessions: list[Path], paper: dict | None) -> dict:
    cells: dict[tuple[str, str], dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for path in sessions:
        summary = summarise_session(path)
        s = summary["settings"]
        task, method = s["task"], s["method"]["name"] if isinstance(s["method"], dict) else s["method"]
        for r in summary["rounds"]:
            if r.get("success_rate") is None:
                continue
            label = f"bc-{s['initial_demos']}" if r["round"] == 0 else method
            cells[(task, label)][r["round"]].append(r["success_rate"])
    rows = []
    for (task, method), by_round in sorted(cells.items()):
        for round_, values in sorted(by_round.items()):
            mean, lo, hi = mean_interval(values)
            rows.append({"task": task, "method": method, "round": round_, "seeds": len(values),
                         "success_rates": values, "mean": mean, "interval95": [lo, hi],
                         "paper": paper_figure(paper, task, method, round_)})
    return {"sessions": [str(p) for p in sessions], "rows": rows}


def write_comparison(result: dict, markdown: Path, note: str = "") -> None:
    lines = ["# First comparison: BC-20, CEIL and AIA", ""]
    if note:
        lines += [note, ""]
    lines += ["| task | method | round | seeds | success (mean, 95% interval) | per seed | paper |",
              "|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lo, hi = r["interval95"]
        per_seed = ", ".join(f"{v:.0%}" for v in r["success_rates"])
        paper = f"{r['paper']}%" if r["paper"] is not None else "–"
        label = f"{r['method'].upper()} (round 0)" if r["method"].startswith("bc-") else r["method"]
        lines.append(f"| {r['task']} | {label} | {r['round']} | {r['seeds']} | {r['mean']:.0%} ({lo:.0%}–{hi:.0%}) "
                     f"| {per_seed} | {paper} |")
    write_bytes_atomic(markdown, ("\n".join(lines) + "\n").encode())
    write_bytes_atomic(markdown.with_suffix(".json"), (json.dumps(result, indent=2) + "\n").encode())
