"""The committed archive (docs/results/archive) keeps each base's history straight: the journal at
a base's path is the one its first cells were trained from, and every cell's round 0 is the
evaluation of a journal the archive holds for its base (a sweep that made the base again keeps
its own in made-again/)."""

import json
from pathlib import Path

import pytest

from aia_engine.bench.sweep.store import MADE_AGAIN, RESULT
from aia_engine.data.journal import read_journal
from aia_engine.data.session import JOURNAL

ARCHIVE = Path(__file__).resolve().parents[1] / "docs" / "results" / "archive"
TABLE2_METHODS = ("bc", "ceil", "aia")  # Table II's cells: ids without a variant's suffix


def round0(journal: Path) -> tuple:
    """What a base's journal says of its round 0: pre-training seconds, success, mean length
    (the seconds tell apart two makings of a base that evaluate alike)."""
    events = read_journal(journal).events
    trained = [e for e in events if e["event"] == "trained" and e["round"] == 0][-1]
    evaluated = [e for e in events if e["event"] == "evaluated" and e["round"] == 0][-1]
    return round(trained["seconds"], 2), evaluated["success_rate"], evaluated["mean_length"]


def cell_round0(cell: dict) -> tuple:
    first = cell["rounds"][0]
    return round(first["train_seconds"], 2), first["success_rate"], first["mean_length"]


def archived_cells() -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(ARCHIVE.glob(f"cells/*/*/*/{RESULT}"))]


@pytest.mark.skipif(not ARCHIVE.is_dir(), reason="no archive in this checkout")
def test_table2_cells_start_from_the_journal_at_their_base_path():
    cells = [
        c for c in archived_cells() if c["method"] in TABLE2_METHODS and c["id"].endswith(f"/s{c['seed']}")
    ]
    assert len(cells) >= 54  # six tasks, three methods, three seeds
    wrong = []
    for cell in cells:
        recorded = round0(ARCHIVE / "shared" / cell["base"] / JOURNAL)
        if recorded != cell_round0(cell):
            wrong.append((cell["id"], cell_round0(cell), recorded))
    assert not wrong, f"base journals that are not the ones these cells were trained from: {wrong}"


@pytest.mark.skipif(not ARCHIVE.is_dir(), reason="no archive in this checkout")
def test_every_cell_starts_from_a_journal_its_base_keeps():
    missing = []
    for cell in archived_cells():
        if not cell.get("base"):
            continue
        base = ARCHIVE / "shared" / cell["base"]
        journals = [base / JOURNAL, *sorted((base / MADE_AGAIN).glob("*.jsonl"))]
        recorded = [round0(j) for j in journals]
        if cell_round0(cell) not in recorded:
            missing.append((cell["id"], cell_round0(cell), recorded))
    assert not missing, f"cells whose base's journal the archive lost: {missing}"
