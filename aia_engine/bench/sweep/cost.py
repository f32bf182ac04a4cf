"""Where a sweep's time goes: each session's phases, read from its journal.

It reads a sweep directory or its archive (which keeps each session's journal). A base
session (``shared/``) holds round 0: recording the demonstrations, pre-training, the
first evaluation. An archive also keeps, in ``made-again/``, the journals of the sweeps that made
a base it holds again; each counts as a base of its own (``BASE/made-again/HASH``), as that time
was spent. A cell's session holds its rounds: teaching episodes, retraining, evaluation (its
round 0 is its base's, repeated in its journal, and not counted again). Durations are the
journal's own: a phase's ``seconds`` where the event records one, otherwise the time between the
events that open and close it. Journals written before demonstrations recorded their own seconds
count each one as the median time between consecutive demonstrations: a stop between a session's
creation and its recording (or in the middle of it) would otherwise count as recording. Work
taken from the cache counts what it took here (a copy), and the time it once took is shown
beside it.
"""

from __future__ import annotations

import json
import statistics
from collections import defaultdict
from pathlib import Path

from aia_engine.bench.sweep.store import MADE_AGAIN
from aia_engine.data.journal import read_journal
from aia_engine.data.session import JOURNAL

PHASES = ("demos", "pretraining", "teaching", "retraining", "evaluation")
SHARED_EVENT = "shared_round_0"


def session_phases(journal: Path) -> dict[str, float]:
    """Seconds per phase of one session, its shared round 0 left out."""
    events = read_journal(journal).events
    shared = any(e["event"] == SHARED_EVENT for e in events)
    out = dict.fromkeys(PHASES, 0.0)
    cached = 0.0
    last = events[0]["time"] if events else 0.0
    demo_gaps: list[float] = []  # of demonstrations that did not record their own seconds
    for e in events:
        kind, round_ = e["event"], e.get("round", 0)
        own = not (shared and round_ == 0)
        if kind == "demo_saved" and own:
            if "seconds" in e:
                out["demos"] += e["seconds"]
            else:
                demo_gaps.append(e["time"] - last)
        elif kind == "episode_saved":
            out["teaching"] += e["time"] - last
        elif kind == "trained" and own:
            out["pretraining" if round_ == 0 else "retraining"] += e.get("seconds", 0.0)
            if e.get("from_cache"):
                cached += e.get("trained_seconds") or 0.0
        elif kind == "evaluated" and own:
            out["evaluation"] += e.get("seconds", 0.0)
        if kind in ("demo_saved", "episode_saved", "trained", "evaluated", "created", SHARED_EVENT):
            last = e["time"]
    out["demos"] += _demo_seconds(demo_gaps)
    return {**{k: round(v, 1) for k, v in out.items()}, "cached_once_took": round(cached, 1)}


def sweep_costs(directory: Path) -> dict:
    """Per base and per cell, the seconds of each phase; medians per method and kind."""
    directory = Path(directory)
    bases = {
        str(p.relative_to(directory / "shared")): session_phases(journal)
        for p in sorted((directory / "shared").glob("*/*")) if (journal := _journal(p)) is not None
    }
    made_again = {
        str(p.relative_to(directory / "shared").with_suffix("")): session_phases(p)
        for p in sorted((directory / "shared").glob(f"*/*/{MADE_AGAIN}/*.jsonl"))
    }
    bases.update(made_again)
    cells = {}
    for result_file in sorted((directory / "cells").glob("*/*/*/result.json")):
        result = json.loads(result_file.read_text())
        journal = _journal(result_file.parent)
        if result.get("same_configuration_as") or journal is None:
            continue
        cells[result["id"]] = {"method": result["method"], "task": result["task"], "base": result["base"],
                               **session_phases(journal)}
    by_method: dict[str, list[dict]] = defaultdict(list)
    for c in cells.values():
        by_method[c["method"]].append(c)
    by_base_method: dict[str, list[dict]] = defaultdict(list)
    for name, b in bases.items():  # TASK/sS-dN-HASH[-METHOD][/made-again/HASH] (config.Base.id)
        by_base_method["-".join(name.split("/")[1].split("-")[3:]) or "bc"].append(b)
    return {
        "bases": bases,
        "cells": cells,
        "median_base": {m: _medians(v) for m, v in sorted(by_base_method.items())},
        "median_cell": {m: _medians(v) for m, v in sorted(by_method.items())},
        "total_seconds": round(sum(_total(b) for b in bases.values()) + sum(_total(c) for c in cells.values()), 1),
        "made_again_bases": len(made_again),
        "made_again_seconds": round(sum(_total(b) for b in made_again.values()), 1),
    }


def _demo_seconds(gaps: list[float]) -> float:
    """Recording time of demonstrations known only by when each was saved: as many as there are,
    each the median time between consecutive ones (the first gap, from the event before them,
    is left out unless it is the only one)."""
    between = gaps[1:] or gaps
    return len(gaps) * statistics.median(between) if gaps else 0.0


def _journal(directory: Path) -> Path | None:
    """A sweep's session journal, or an archive's copy of it beside where the session was."""
    for journal in (directory / "session" / JOURNAL, directory / JOURNAL):
        if journal.is_file():
            return journal
    return None


def _total(phases: dict) -> float:
    return sum(phases[k] for k in PHASES)


def _medians(rows: list[dict]) -> dict:
    return {**{k: round(statistics.median(r[k] for r in rows), 1) for k in PHASES},
            "total": round(statistics.median(_total(r) for r in rows), 1), "n": len(rows)}
