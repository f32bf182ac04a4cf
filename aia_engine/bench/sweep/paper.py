"""The paper's figure for one of our numbers, where the paper has one (``paper_results.json``).

The paper reports one protocol (RLBench in CoppeliaSim, human teachers, 20 demonstrations
unless a column says otherwise), so a figure is put beside ours only when the demonstrations
match: BC-N at round 0 (Table I); CEIL after rounds 1-3 (Table I); AIA after its last round
(Fig. 7 as quoted in the text, which does not say after how many rounds; its CEIL on push_button,
59%, is Table I's after one round, so it may be one); the cumulative stage rates of BC-20, CEIL
and AIA (Table II, which does not say either).
"""

from __future__ import annotations

PAPER_DEMOS = 20
TABLE_II_COLUMNS = ("bc", "ceil", "aia")


def paper_success(
    paper: dict | None, task: str, method: str, demos: int, round_: int, final: bool
) -> float | None:
    """The paper's success rate in percent for ``method`` on ``task`` after ``round_``."""
    if not paper:
        return None
    table = paper.get("table_I_baselines", {})
    row, columns = table.get(task), table.get("columns", [])
    if method == "bc" and round_ == 0:
        column = f"bc_{demos}"
    elif method == "ceil" and demos == PAPER_DEMOS:
        column = {1: "ceil_1_iter", 2: "ceil_2_iters", 3: "ceil_3_iters"}.get(round_)
    elif method == "aia" and demos == PAPER_DEMOS and final:
        return paper.get("figure_7_overall_quoted_in_text", {}).get(task, {}).get("aia")
    else:
        return None
    return row[columns.index(column)] if row and column in columns else None


def paper_stages(paper: dict | None, task: str, method: str, demos: int) -> list[list] | None:
    """Table II's [stage, percent] pairs for BC-20, CEIL or AIA on ``task``."""
    if not paper or method not in TABLE_II_COLUMNS or demos != PAPER_DEMOS:
        return None
    rows = paper.get("table_II_task_decomposition", {}).get(task)
    if not rows:
        return None
    column = 1 + TABLE_II_COLUMNS.index(method)
    return [[row[0], row[column]] for row in rows]
