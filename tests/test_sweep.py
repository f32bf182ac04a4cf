"""`aia bench sweep`: presets expand to the cells the paper's tables need, bad input is refused,
a tiny sweep shares round 0 and writes results, a killed sweep resumes without redoing
finished cells, and the report's figures are exact and render."""

import json
import os
import io
import shutil
import signal
import subprocess
import sys
import tarfile
import threading
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from aia_engine.bench.sweep.carry import unfinished_dirs
from aia_engine.bench.sweep.config import Overrides, load_sweep, parse_runs, parse_sweep, preset_names
from aia_engine.bench.sweep.estimate import job_seconds, known_seconds, wall_seconds
from aia_engine.bench.sweep.executors import LocalExecutor
from aia_engine.bench.sweep.report import aggregate, cell_labels, collect_pages, write_report
from aia_engine.render.markdown import escape as md
from aia_engine.bench.sweep.run import run_sweep
from aia_engine.bench.sweep.store import SweepStore, merged_cells, runs_that_did_work
from aia_engine.cli import main
from aia_engine.data.journal import read_journal
from aia_engine.data.session import Session, SessionError
from aia_engine.teach.loop import Resources
from aia_engine.teach.sessions import create_from_base

TINY = """
tasks = ["push_button"]
seeds = [0]
methods = {methods}

[settings]
demos = 2
rounds = 1
episodes_per_round = 1
eval_episodes = 2
pretrain_updates = 2
finetune_epochs = 1
"""
SVG = "{http://www.w3.org/2000/svg}"


def tiny_sweep(tmp_path, methods) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(methods=json.dumps(methods)))
    return path


# -- configuration -------------------------------------------------------------------------


def test_presets_expand_to_the_cells_the_paper_needs():
    counts = {name: len(load_sweep(name).cells) for name in preset_names()}
    assert counts == {"fig6a": 18, "fig6b": 21, "fig6c": 9, "fig6d": 6, "fig7": 108, "quick": 12,
                      "table1": 72, "table2": 54, "teachers": 54}
    table1 = load_sweep("table1", Overrides(tasks=("push_button",), seeds=(0,)))
    # Readable, stable ids: the protocol's cells have no hash, the others a hash of what differs.
    assert [c.id for c in table1.cells] == [
        "push_button/bc/s0-3517f1d0", "push_button/bc/s0", "push_button/bc/s0-4a6ce8a4",
        "push_button/ceil/s0",
    ]
    assert [c.setting["demos"] for c in table1.cells] == [10, 20, 100, 20]
    assert "rounds" not in table1.cells[0].setting  # BC never teaches: teaching settings are not its
    # BC-20 and CEIL of a seed share one round 0; BC-10 and BC-100 have their own.
    assert len({c.base for c in table1.cells}) == 3 and table1.cells[1].base == table1.cells[3].base
    # Presets run into one directory share cells: the headline table's cells are Fig. 7's.
    fig7 = {c.id for c in load_sweep("fig7").cells}
    assert {c.id for c in load_sweep("table2").cells} <= fig7
    assert {c.id for c in table1.cells} & fig7 == {"push_button/bc/s0", "push_button/ceil/s0"}
    # The ablation point that is AIA itself is one computation under two names.
    trunc10 = next(c for c in load_sweep("fig6b").cells if c.method == "aia-trunc-10" and c.seed == 0)
    aia = next(c for c in load_sweep("fig7").cells if c.id == "take_lid_off_saucepan/aia/s0")
    assert trunc10.work_key() == aia.work_key() and trunc10.id != aia.id
    teachers = load_sweep("teachers", Overrides(tasks=("push_button",), seeds=(0,)))
    assert [c.setting["teacher"] for c in teachers.cells] == ["expert", "typical", "novice"]
    assert [c.spec(1).teacher for c in teachers.cells] == ["expert", "typical", "novice"]


def test_command_line_overrides_change_the_cells_they_touch():
    sweep = load_sweep("table2", Overrides(seeds=(0, 1), methods=("aia",), settings={"eval_episodes": 20}))
    assert len(sweep.cells) == 6 * 2
    assert {c.method for c in sweep.cells} == {"aia"} and {c.seed for c in sweep.cells} == {0, 1}
    assert all(c.spec(1).eval_episodes == 20 for c in sweep.cells)
    assert all(c.id.startswith(f"{c.task}/aia/s{c.seed}-") for c in sweep.cells)
    data = {"tasks": ["push_button"], "methods": ["ceil"], "settings": {"rounds": [1, 2]}}
    grid = parse_sweep(data, "t", "test")
    assert [c.setting["rounds"] for c in grid.cells] == [1, 2] and len({c.id for c in grid.cells}) == 2


@pytest.mark.parametrize("text, problem", [
    ('tasks = ["push_button"\nseeds = [0]\n', "line 2"),
    ('tasks = ["juggle"]\nmethods = ["aia"]\n', "unknown task 'juggle'; valid tasks: pick_and_lift"),
    ('tasks = ["push_button"]\nmethods = ["magic"]\n', "unknown method 'magic'; valid methods: bc"),
    ('methods = ["aia"]\n[settings]\ndemo = 3\n', "unknown key(s) demo; valid keys: demos"),
    ('methods = ["aia"]\n[settings]\nteacher = "genius"\n', "unknown teacher profile 'genius'"),
    ('methods = ["aia"]\n[settings]\nrounds = 0\n', "rounds must be a whole number >= 1"),
])
def test_a_bad_sweep_file_is_refused_naming_file_and_problem(tmp_path, capsys, text, problem):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["bench", "sweep", str(path), "--dir", str(tmp_path / "sw")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err.replace("\n", "") and problem in err.replace("\n", "")
    assert not (tmp_path / "sw").exists()


def test_unknown_preset_and_executor_exit_2_listing_valid_values(tmp_path, capsys):
    assert main(["bench", "sweep", "tabel1", "--dir", str(tmp_path / "sw")]) == 2
    assert "unknown preset 'tabel1'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["bench", "sweep", "quick", "--executor", "slurm"])
    assert info.value.code == 2 and "choose from 'local', 'ray'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["bench", "sweep", "quick", "--tasks", "push_button,juggle"])
    assert info.value.code == 2 and "unknown task 'juggle'" in capsys.readouterr().err
    assert main(["bench", "presets"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in preset_names())
    assert parse_runs("local:1, local:2,ray:2") == [("local", 1), ("local", 2), ("ray", 2)]
    with pytest.raises(SystemExit) as info:
        main(["bench", "scaling", "quick", "--dir", str(tmp_path / "m"), "--runs", "local:0"])
    assert info.value.code == 2 and "is not EXECUTOR:WORKERS" in capsys.readouterr().err


# -- running -------------------------------------------------------------------------------

TINY_METHODS = ["bc", "ceil", "aia", "aia-trunc-10"]


def sweep_cli(toml: Path, directory: Path, *flags: str) -> int:
    return main(["bench", "sweep", str(toml), "--dir", str(directory), *flags])


@pytest.fixture(scope="module")
def tiny_local(tmp_path_factory):
    """The tiny sweep run once on one local worker: (its file, its directory, what it said)."""
    root = tmp_path_factory.mktemp("tiny")
    toml = tiny_sweep(root, TINY_METHODS)
    lines: list[str] = []
    sweep = load_sweep(str(toml))
    outcome = run_sweep(sweep, SweepStore(root / "sw"), LocalExecutor(1), Resources(1, 1), lines.append)
    assert outcome.complete, outcome.failed
    return toml, root / "sw", "\n".join(lines)


def test_tiny_sweep_shares_round_0_and_writes_results(tiny_local, tmp_path, capsys):
    toml, directory, said = tiny_local
    sweep = load_sweep(str(toml))
    ids = [c.id for c in sweep.cells]
    results = {i: json.loads((directory / "cells" / i / "result.json").read_text()) for i in ids}
    assert [r["final_round"] for r in results.values()] == [0, 1, 1, 1]
    assert all(len(r["rounds"][0]["stage_rates"]) == 3 for r in results.values())
    # aia-trunc-10 is AIA under another name: copied from it, not computed again.
    trunc = results[ids[3]]
    assert trunc["same_configuration_as"] == ids[2] and trunc["rounds"] == results[ids[2]]["rounds"]
    assert not (directory / "cells" / ids[3] / "session").exists() and f"copied {ids[3]}" in said
    # One pre-training per standardisation of the demonstrations: BC and CEIL share BC's round 0,
    # AIA has its own (its demonstrations standardised as AIA's); each cell links its base's
    # checkpoint and repeats its events.
    assert sweep.cells[0].base == sweep.cells[1].base != sweep.cells[2].base
    assert sweep.cells[2].base.method == "aia" and sweep.cells[2].base.id.endswith("-aia")
    round0 = ("demo_saved", "trained", "evaluated")
    for cells in ((0, 1), (2,)):
        base_dir = directory / "shared" / sweep.cells[cells[0]].base.id
        base = Session.open(base_dir / "session")
        assert base.spec.method == sweep.cells[cells[0]].base.method
        base_events = [e for e in read_journal(base.journal.path).events if e["event"] in round0]
        checkpoint = base.checkpoint_path(0)
        for i in (ids[c] for c in cells):
            session = Session.open(directory / "cells" / i / "session")
            events = read_journal(session.journal.path).events
            assert [e for e in events if e["event"] in round0 and e.get("round", 0) == 0] == base_events
            assert [e["event"] for e in events].count("shared_round_0") == 1
            assert session.checkpoint_path(0).read_bytes() == checkpoint.read_bytes()
            assert os.stat(session.checkpoint_path(0)).st_ino == os.stat(checkpoint).st_ino
        assert (base_dir / "log.txt").read_text().count("pre-training") == 1
    base = Session.open(directory / "shared" / sweep.cells[0].base.id / "session")
    assert not any("pre-training" in (directory / "cells" / i / "log.txt").read_text() for i in ids[1:3])
    # Round 0 belongs to its settings: a session with other demonstrations cannot start from it.
    other = load_sweep(str(toml), Overrides(settings={"demos": 3})).cells[1]
    with pytest.raises(SessionError, match="initial_demos differ"):
        create_from_base(other.spec(1), tmp_path / "other", base)
    # Run again from the command line: everything is skipped and nothing rewritten.
    before = {i: (directory / "cells" / i / "result.json").read_bytes() for i in ids}
    assert sweep_cli(toml, directory, "--workers", "1") == 0
    out = capsys.readouterr().out
    assert all(f"skipped {i} (finished earlier)" in out for i in ids)
    assert {i: (directory / "cells" / i / "result.json").read_bytes() for i in ids} == before
    report = tmp_path / "report"
    assert main(["bench", "report", str(directory), "--out", str(report)]) == 0
    names = sorted(p.name for p in report.iterdir())
    assert names == ["tiny-heatmap.svg", "tiny-rounds.svg", "tiny.json", "tiny.md"]
    data = json.loads((report / "tiny.json").read_text())
    assert data["labels"] == ["bc-2", "ceil", "aia", "aia-trunc-10"] and data["cells"]["finished"] == 4
    for svg in ("tiny-heatmap.svg", "tiny-rounds.svg"):
        assert ET.parse(report / svg).getroot().tag == f"{SVG}svg"


def test_a_dry_run_estimates_from_the_jobs_finished_in_the_directory(tiny_local, capsys):
    toml, directory, _ = tiny_local
    known = known_seconds(SweepStore(directory))
    # The base and the two cells that ran are timed, each under its task and under any task.
    assert sorted({(kind, task) for kind, task, _ in known}) == [
        ("base", "*"), ("base", "push_button"), ("cell", "*"), ("cell", "push_button")]
    assert all(t > 0 for key, times in known.items() if key[0] == "base" for t in times)
    # The same sweep on another seed: a new base and cells like the finished ones, all timed.
    assert sweep_cli(toml, directory, "--seeds", "7", "--workers", "2", "--dry-run") == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "to run: 2 shared base(s) and 3 cell(s); about 0 h 0" in out and "for the 5 job(s)" in out
    assert "no finished job like them" not in out
    # Another teacher has no finished cell like it: said, not guessed.
    assert sweep_cli(toml, directory, "--teacher", "novice", "--dry-run") == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "2 job(s) have no finished job like them to go by" in out
    assert sweep_cli(toml, directory, "--dry-run") == 0
    assert "nothing to run: every cell has finished" in capsys.readouterr().out


def test_an_archive_holds_the_results_without_sessions_and_a_rerun_from_it_skips_them(
    tiny_local, tmp_path, capsys
):
    toml, directory, _ = tiny_local
    archive = tmp_path / "archive"
    assert main(["bench", "archive", str(directory), "--out", str(archive)]) == 0
    assert "archived 4 finished cell(s)" in capsys.readouterr().out
    files = sorted(p.relative_to(archive) for p in archive.rglob("*") if p.is_file())
    assert not any("session" in f.parts for f in files)
    # Each finished session's journal sits beside where the session was: costs read it.
    journals = [f for f in files if f.name == "journal.jsonl"]
    assert {f.parts[0] for f in journals} == {"cells", "shared"}
    for journal in journals:
        assert (archive / journal).read_bytes() == (directory / journal.parent / "session" / journal.name).read_bytes()
    assert all(f.name == "journal.jsonl" for f in files if f.parts[0] == "shared")
    from aia_engine.bench.sweep.cost import sweep_costs

    assert sweep_costs(archive) == sweep_costs(directory)
    ids = [c.id for c in load_sweep(str(toml)).cells]
    for i in ids:
        kept = archive / "cells" / i / "result.json"
        assert kept.read_bytes() == (directory / "cells" / i / "result.json").read_bytes()
    # The report reads the archive as it reads the sweep.
    for source, out in ((directory, tmp_path / "a"), (archive, tmp_path / "b")):
        assert main(["bench", "report", str(source), "--out", str(out)]) == 0
    assert (tmp_path / "a" / "tiny.json").read_bytes() == (tmp_path / "b" / "tiny.json").read_bytes()
    # A sweep resumed into the archive has nothing left to run.
    assert sweep_cli(toml, archive, "--dry-run") == 0
    assert "nothing to run: every cell has finished" in capsys.readouterr().out
    # Bad input: not a sweep directory, or the sweep itself as the archive.
    assert main(["bench", "archive", str(tmp_path / "nowhere"), "--out", str(tmp_path / "x")]) == 1
    assert "not a sweep directory" in capsys.readouterr().err
    assert main(["bench", "archive", str(directory), "--out", str(directory)]) == 1
    assert "another directory" in capsys.readouterr().err


def test_a_run_that_found_every_cell_done_leaves_the_archive_as_it_was(tiny_local, tmp_path, capsys):
    toml, finished, _ = tiny_local
    directory, archive = tmp_path / "sw", tmp_path / "archive"
    shutil.copytree(finished, directory, symlinks=True)
    assert main(["bench", "archive", str(directory), "--out", str(archive)]) == 0
    before = {p: p.read_bytes() for p in archive.rglob("*") if p.is_file()}
    runs = len(read_journal(directory / "runs.jsonl").events)
    assert sweep_cli(toml, directory) == 0  # resumed: every cell is done, so nothing runs
    assert len(read_journal(directory / "runs.jsonl").events) == runs + 1  # the sweep dir records it
    assert main(["bench", "archive", str(directory), "--out", str(archive)]) == 0
    capsys.readouterr()
    assert {p: p.read_bytes() for p in archive.rglob("*") if p.is_file()} == before


def test_a_base_journal_in_the_archive_is_kept_when_another_sweep_made_the_base_again(
    tiny_local, tmp_path, capsys
):
    toml, first, _ = tiny_local
    archive, second = tmp_path / "archive", tmp_path / "second"
    assert main(["bench", "archive", str(first), "--out", str(archive)]) == 0
    bases = sorted(archive.glob("shared/*/*/journal.jsonl"))
    assert bases
    kept = {b: b.read_bytes() for b in bases}
    # A second sweep made the same bases again (another host, another commit): other journals.
    shutil.copytree(first, second, symlinks=True)
    for base in bases:
        remade = second / base.relative_to(archive).parent / "session" / "journal.jsonl"
        lines = remade.read_bytes().splitlines(keepends=True)
        remade.write_bytes(lines[0] + lines[0] + b"".join(lines[1:]))
        assert remade.read_bytes() != kept[base]
    from aia_engine.bench.sweep.cost import PHASES, sweep_costs

    before = sweep_costs(archive)
    assert main(["bench", "archive", str(second), "--out", str(archive)]) == 0
    capsys.readouterr()
    assert {b: b.read_bytes() for b in bases} == kept
    # The second sweep's journals are kept beside them, once however often it is archived, and
    # the time it spent making the bases again counts in the cost.
    again = {b: sorted((b.parent / "made-again").glob("*.jsonl")) for b in bases}
    assert all(len(copies) == 1 for copies in again.values())
    for base, (copy,) in again.items():
        assert copy.read_bytes() == (second / base.relative_to(archive).parent / "session" / "journal.jsonl").read_bytes()
    assert main(["bench", "archive", str(second), "--out", str(archive)]) == 0
    assert {b: sorted((b.parent / "made-again").glob("*.jsonl")) for b in bases} == again
    after = sweep_costs(archive)
    made_again = [after["bases"][str(c.relative_to(archive / "shared").with_suffix(""))] for (c,) in again.values()]
    assert len(after["bases"]) == len(before["bases"]) + len(bases)
    assert after["made_again_seconds"] == pytest.approx(sum(sum(b[k] for k in PHASES) for b in made_again), abs=0.5)
    assert after["made_again_seconds"] > 0 and before["made_again_seconds"] == 0
    assert after["total_seconds"] == pytest.approx(before["total_seconds"] + after["made_again_seconds"], abs=0.5)
    assert main(["bench", "cost", str(archive)]) == 0
    assert f"making {len(bases)} base(s) again" in " ".join(capsys.readouterr().out.split())
    # A base the archive lacks is still archived.
    bases[0].unlink()
    assert main(["bench", "archive", str(second), "--out", str(archive)]) == 0
    assert bases[0].read_bytes() != kept[bases[0]]


def test_a_pack_carries_the_unfinished_cells_and_bases_to_an_archive_that_resumes_them(
    tiny_local, tmp_path, capsys
):
    toml, finished, _ = tiny_local
    cells = {c.method: c for c in load_sweep(str(toml)).cells}
    directory, resumed, pack_file = tmp_path / "sw", tmp_path / "resumed", tmp_path / "pack.tar.gz"
    shutil.copytree(finished, directory, symlinks=True)
    store = SweepStore(directory)
    # CEIL stopped mid-cell (its session, no result); AIA's cell never started (its base, no cell).
    store.result_path(cells["ceil"].id).unlink()
    (store.session_path(cells["ceil"].id) / "lock").write_text("{}")  # left by a killed run
    shutil.rmtree(store.cell_dir(cells["aia"].id))
    expected = sorted(
        [store.cell_dir(cells["ceil"].id).relative_to(directory),
         store.base_dir(cells["aia"].base).relative_to(directory)]
    )
    assert unfinished_dirs(store) == expected
    assert main(["bench", "pack", str(directory), "--out", str(pack_file), "--commit", "abc1234"]) == 0
    assert "packed 2 unfinished" in capsys.readouterr().out
    with tarfile.open(pack_file) as tar:
        names = tar.getnames()
    assert not any(Path(n).name == "lock" for n in names)
    # Into a copy of the archive, less the sessions: the sweep resumes and computes the same.
    assert main(["bench", "archive", str(directory), "--out", str(resumed)]) == 0
    assert main(["bench", "unpack", str(pack_file), "--dir", str(resumed), "--commit", "abc1234"]) == 0
    assert "unpacked 2 director(ies)" in capsys.readouterr().out
    assert sweep_cli(toml, resumed) == 0
    def outcomes(store: SweepStore, method: str) -> list[dict]:  # each round's, less its timings
        rounds = store.result(cells[method].id)["rounds"]
        return [{k: v for k, v in r.items() if not k.endswith("_seconds")} for r in rounds]

    for method in ("ceil", "aia"):
        assert outcomes(SweepStore(resumed), method) == outcomes(SweepStore(finished), method)
    # Bad input: each refused with the fix, and the sweep directory left as it was.
    before = {p: p.read_bytes() for p in resumed.rglob("*") if p.is_file()}
    assert main(["bench", "unpack", str(pack_file), "--dir", str(resumed)]) == 1
    assert "exists: this sweep directory has that part already" in capsys.readouterr().err
    fresh = tmp_path / "fresh"
    assert main(["bench", "unpack", str(pack_file), "--dir", str(fresh), "--commit", "def5678"]) == 1
    assert "packed by a sweep at abc1234, not def5678" in capsys.readouterr().err
    (tmp_path / "notes.txt").write_text("not a pack")
    assert main(["bench", "unpack", str(tmp_path / "notes.txt"), "--dir", str(fresh)]) == 1
    assert "not a pack" in capsys.readouterr().err
    outside = tmp_path / "outside.tar.gz"
    with tarfile.open(outside, "w:gz") as tar:
        for name in ("carried.json", "sweeps/table2.json"):
            info = tarfile.TarInfo(name)
            info.size = 2
            tar.addfile(info, io.BytesIO(b"{}"))
    assert main(["bench", "unpack", str(outside), "--dir", str(fresh)]) == 1
    assert "sweeps/table2.json is not a file of a sweep's cells/ or shared/" in capsys.readouterr().err
    assert not fresh.exists()
    with SweepStore(directory).lock():
        assert main(["bench", "pack", str(directory), "--out", str(tmp_path / "p2.tar.gz")]) == 1
    assert "is being written by" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in resumed.rglob("*") if p.is_file()} == before


GIT_ENV = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t", "WORKERS": "1"}
BENCH = Path(__file__).resolve().parents[1] / "bench"


def git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], env=GIT_ENV, check=True, capture_output=True,
                          text=True).stdout


def runner_repos(finished: Path, tmp_path: Path) -> tuple[Path, Path, Path]:
    """A checkout and a pinned worktree of their own, each with this interpreter's aia as
    `make` installs it, and a copy of the finished tiny sweep: (checkout, worktree, sweep)."""
    checkout, worktree, directory = tmp_path / "main", tmp_path / "wt", tmp_path / "sw"
    for repo in (checkout, worktree):
        repo.mkdir()
        git(repo, "init", "-q")
        (repo / ".venv").symlink_to(sys.prefix)
        (repo / "README.md").write_text("x\n")
        git(repo, "add", "README.md")
        git(repo, "commit", "-q", "-m", "start")
    shutil.copytree(finished, directory, symlinks=True)
    return checkout, worktree, directory


def test_the_runner_keeps_a_pack_through_units_found_done_and_removes_it_with_new_results(tiny_local, tmp_path):
    """bench/sweep_by_seed.sh on the tiny sweep: a unit that an earlier run finished makes no
    commit and leaves the pack; the unit that lands new results commits them and the pack's
    removal together, and leaves the pack of a sweep at another commit as it is. PRESET@seed
    runs a seed's tasks as one unit, titled by the seed."""
    toml, finished, _ = tiny_local
    checkout, worktree, directory = runner_repos(finished, tmp_path)
    sha = git(worktree, "rev-parse", "--short", "HEAD").strip()
    results = checkout / "docs" / "results"
    pack, others = f"docs/results/unfinished-{sha}.tar.gz", "docs/results/unfinished-0123abc.tar.gz"
    assert main(["bench", "archive", str(directory), "--out", str(results / "archive"), "--commit", "abc1234"]) == 0
    assert main(["bench", "report", str(results / "archive"), "--out", str(results)]) == 0
    assert main(["bench", "cost", str(results / "archive"), "--json", str(results / "sweep_cost.json")]) == 0
    (checkout / pack).write_bytes(b"the unit in progress")
    (checkout / others).write_bytes(b"another sweep's unit in progress")
    git(checkout, "add", "docs")
    git(checkout, "commit", "-q", "-m", "results so far, and a pack")

    def run(presets: str) -> None:
        done = subprocess.run(["bash", str(BENCH / "sweep_by_seed.sh"), str(worktree), presets, "0"], cwd=tmp_path,
                              env={**GIT_ENV, "CHECKOUT": str(checkout), "SWEEP_DIR": str(directory)},
                              capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, (done.stderr, (directory / "by_seed.log").read_text())

    commits = git(checkout, "rev-list", "--count", "HEAD")
    run(str(toml))  # every cell is in the archive: the unit is found done
    assert git(checkout, "rev-list", "--count", "HEAD") == commits
    assert git(checkout, "ls-files", pack).strip()
    assert (checkout / pack).is_file() and not git(checkout, "status", "--porcelain", "--untracked-files=no")
    bc = next(c for c in load_sweep(str(toml)).cells if c.method == "bc")
    git(checkout, "rm", "-q", f"docs/results/archive/cells/{bc.id}/result.json")
    git(checkout, "commit", "-q", "-m", "one result less")
    SweepStore(directory).result_path(bc.id).unlink()
    run(f"{toml}@seed")  # BC's cell runs again: new results, and the pack goes with them
    assert git(checkout, "log", "-1", "--format=%s") == f"results: tiny, seed 0, at {sha}, with the reports\n"
    changed = git(checkout, "show", "--name-status", "--format=", "HEAD").splitlines()
    assert f"D\t{pack}" in changed and not any(others in line for line in changed)
    assert f"A\tdocs/results/archive/cells/{bc.id}/result.json" in changed
    assert not (checkout / pack).exists() and not git(checkout, "status", "--porcelain", "--untracked-files=no")
    assert (checkout / others).read_bytes() == b"another sweep's unit in progress"
    assert "seed 0: start at" in (directory / "by_seed.log").read_text()


def test_the_runner_refuses_a_unit_it_does_not_know(tiny_local, tmp_path):
    toml, finished, _ = tiny_local
    checkout, worktree, directory = runner_repos(finished, tmp_path)
    done = subprocess.run(["bash", str(BENCH / "sweep_by_seed.sh"), str(worktree), f"{toml}@task", "0"],
                          env={**GIT_ENV, "CHECKOUT": str(checkout), "SWEEP_DIR": str(directory)},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "the only unit after @ is 'seed'" in done.stderr


def test_stopping_a_sweep_commits_what_it_finished_and_packs_the_rest(tiny_local, tmp_path):
    """bench/stop_sweep.sh: the runner's whole process group stopped; the cells it finished into
    the archive with the reports, the unfinished one in the pack, in one commit."""
    toml, finished, _ = tiny_local
    checkout, worktree, directory = runner_repos(finished, tmp_path)
    ceil = next(c for c in load_sweep(str(toml)).cells if c.method == "ceil")
    SweepStore(directory).result_path(ceil.id).unlink()  # started, not finished: its session stays
    runner = subprocess.Popen(["setsid", "sleep", "600"])  # a runner in a session of its own
    reaper = threading.Thread(target=runner.wait, daemon=True)  # as its parent shell would
    reaper.start()
    (directory / "runner.pid").write_text(f"{runner.pid}\n")
    done = subprocess.run(["bash", str(BENCH / "stop_sweep.sh"), str(worktree)],
                          env={**GIT_ENV, "CHECKOUT": str(checkout), "SWEEP_DIR": str(directory)},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, (done.stderr, (directory / "by_seed.log").read_text())
    reaper.join(timeout=60)
    assert runner.returncode == -signal.SIGTERM
    sha = git(worktree, "rev-parse", "--short", "HEAD").strip()
    assert git(checkout, "log", "-1", "--format=%s") == (
        f"results: what the sweep at {sha} finished, and its unfinished cells and bases packed to resume on a fresh disk\n")
    changed = git(checkout, "show", "--name-status", "--format=", "HEAD").splitlines()
    bc = next(c for c in load_sweep(str(toml)).cells if c.method == "bc")
    assert f"A\tdocs/results/archive/cells/{bc.id}/result.json" in changed
    assert f"A\tdocs/results/archive/cells/{ceil.id}/result.json" not in changed
    assert f"A\tdocs/results/unfinished-{sha}.tar.gz" in changed and "A\tdocs/results/sweep_cost.json" in changed
    with tarfile.open(checkout / "docs" / "results" / f"unfinished-{sha}.tar.gz") as tar:
        carried = json.load(tar.extractfile("carried.json"))
    assert carried["commit"] == sha and carried["dirs"] == [f"cells/{ceil.id}"]
    assert not git(checkout, "status", "--porcelain", "--untracked-files=no")


def test_one_command_starts_the_runner_from_its_own_copies_and_refuses_what_it_cannot_start(tiny_local, tmp_path):
    """bench/start_sweep.sh on a disk that has the worktree: the runner starts in the
    background from copies of the committed runner scripts, finishes the tiny sweep and commits
    it; a commit that is not there and a runner already running are refused with the fix."""
    toml, finished, _ = tiny_local
    checkout = tmp_path / "main"
    (checkout / "bench").mkdir(parents=True)
    for name in ("start_sweep.sh", "sweep_by_seed.sh", "stop_sweep.sh", "sweep_lib.sh"):
        shutil.copy(BENCH / name, checkout / "bench" / name)
    git(checkout, "init", "-q")
    (checkout / ".venv").symlink_to(sys.prefix)
    git(checkout, "add", "bench")
    git(checkout, "commit", "-q", "-m", "start")
    sha = git(checkout, "rev-parse", "--short", "HEAD").strip()
    worktree = tmp_path / f"sweep-{sha}"
    git(checkout, "worktree", "add", "-q", "--detach", str(worktree), sha)
    (worktree / ".venv").symlink_to(sys.prefix)
    directory = tmp_path / "sweeps" / f"run-{sha}"
    shutil.copytree(finished, directory, symlinks=True)
    (checkout / "bench" / "sweep_lib.sh").write_text("edited, not committed\n")  # never copied

    def start(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["bash", str(checkout / "bench" / "start_sweep.sh"), *args], env=GIT_ENV,
                              capture_output=True, text=True, timeout=300)

    done = start(sha, str(toml), "0")
    assert done.returncode == 0, done.stderr
    assert f"at {sha} into {directory}" in done.stdout and f"sweeps/bin-{sha}/stop.sh" in done.stdout
    log = directory / "by_seed.log"
    for _ in range(900):  # the runner is in a session of its own: its log says when it is done
        if log.exists() and "seeds 0: done" in log.read_text():
            break
        time.sleep(1)
    assert "seeds 0: done" in log.read_text(), (tmp_path / "sweeps" / f"run-{sha}.out").read_text()
    assert git(checkout, "log", "-1", "--format=%s").startswith("results: tiny, ")
    assert git(checkout, "log", "-1", "--format=%s").endswith(f"at {sha}, with the reports\n")
    copies = tmp_path / "sweeps" / f"bin-{sha}"
    assert (copies / "sweep_lib.sh").read_text() == (BENCH / "sweep_lib.sh").read_text()
    stop = (copies / "stop.sh").read_text()
    assert f"SWEEP_DIR={directory}" in stop and f"stop_sweep.sh {worktree}" in stop
    # Bad input: each refused with the fix, nothing started.
    done = start("0000000", str(toml), "0")
    assert done.returncode == 2 and "0000000 is not a commit of" in done.stderr
    runner = subprocess.Popen(["sleep", "600"])
    try:
        (directory / "runner.pid").write_text(f"{runner.pid}\n")
        done = start(sha, str(toml), "0")
        assert done.returncode == 2 and f"already running into {directory}" in done.stderr
        assert f"stop it first with {copies}/stop.sh" in done.stderr
    finally:
        runner.kill()
        runner.wait()


def test_runs_that_did_work_drops_only_runs_that_ran_copied_and_failed_nothing():
    def run(**fields) -> bytes:
        return (json.dumps({"event": "run", "ran": 0, "copied": 0, "failed": [], **fields}) + "\n").encode()

    worked = [run(ran=2), run(copied=1), run(failed=["push_button/aia/s0"])]
    runs = run() + worked[0] + run() + worked[1] + worked[2] + b'{"event": "run", "ra'
    assert runs_that_did_work(runs) == b"".join(worked) + b'{"event": "run", "ra'
    assert runs_that_did_work(b"") == b""


def test_each_archived_result_names_the_commit_that_computed_it(tmp_path, capsys):
    sweep, archive, out = tmp_path / "sweep", tmp_path / "archive", tmp_path / "out"
    synthetic_sweep(sweep)

    def archived(cell_id: str) -> dict:
        return json.loads((archive / "cells" / cell_id / "result.json").read_text())

    def report() -> tuple[str, dict]:
        assert main(["bench", "report", str(archive), "--out", str(out)]) == 0
        return (out / "demo.md").read_text(), json.loads((out / "demo.json").read_text())["commits"]

    assert main(["bench", "archive", str(sweep), "--out", str(archive)]) == 0
    assert "commit" not in archived("push_button/aia/s0")
    assert "18 finished cells name no commit (archived without `--commit`)." in report()[0]
    # Archived with the sweep's commit: every result names it and is otherwise unchanged.
    assert main(["bench", "archive", str(sweep), "--out", str(archive), "--commit", "abc1234"]) == 0
    source = json.loads((sweep / "cells" / "push_button" / "aia" / "s0" / "result.json").read_text())
    assert archived("push_button/aia/s0") == {**source, "commit": "abc1234"}
    # A later run at another commit keeps the commit of each result it did not compute again...
    changed = sweep / "cells" / "close_microwave" / "ceil" / "s1" / "result.json"
    changed.write_text(json.dumps({**json.loads(changed.read_text()), "final_round": 1}))
    assert main(["bench", "archive", str(sweep), "--out", str(archive), "--commit", "def5678"]) == 0
    assert archived("push_button/aia/s0")["commit"] == "abc1234"
    assert archived("close_microwave/ceil/s1")["commit"] == "def5678"  # ...and names it for one it did
    # A result that names its own commit keeps it.
    own = sweep / "cells" / "push_button" / "bc" / "s2" / "result.json"
    own.write_text(json.dumps({**json.loads(own.read_text()), "commit": "0123abcd"}))
    assert main(["bench", "archive", str(sweep), "--out", str(archive), "--commit", "def5678"]) == 0
    assert archived("push_button/bc/s2")["commit"] == "0123abcd"
    text, commits = report()
    assert list(commits.items()) == [("abc1234", 16), ("0123abcd", 1), ("def5678", 1)]  # most first
    assert "Computed at commits `abc1234` (16 cells), `0123abcd` (1 cell), `def5678` (1 cell)." in text
    # Bad input: a commit that is not one, a damaged result; the archive is left as it was.
    before = {p: p.read_bytes() for p in archive.rglob("*") if p.is_file()}
    with pytest.raises(SystemExit) as exit_:
        main(["bench", "archive", str(sweep), "--out", str(archive), "--commit", "HEAD"])
    assert exit_.value.code == 2 and "not a commit id: 'HEAD'" in capsys.readouterr().err
    own.write_text("{not json")
    assert main(["bench", "archive", str(sweep), "--out", str(archive), "--commit", "def5678"]) == 1
    assert "result.json is damaged (not valid JSON); delete it to run the cell again" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in archive.rglob("*") if p.is_file()} == before


def test_the_commit_line_counts_cells_in_words():
    from aia_engine.render.sweep import ran_at

    none = "(archived without `--commit`)."
    assert ran_at({"abc1234": 1}) == "Computed at commit `abc1234` (1 cell)."
    assert ran_at({"": 1}) == f"1 finished cell names no commit {none}"
    assert ran_at({"a1b2": 2, "": 3}) == f"Computed at commit `a1b2` (2 cells). 3 finished cells name no commit {none}"
    assert ran_at({}) == "No finished cell yet."


def test_job_times_are_medians_of_their_kind_and_fill_the_free_worker():
    known = {("cell", "a", "x"): [10.0, 30.0, 20.0], ("cell", "*", "x"): [10.0, 30.0, 20.0, 60.0],
             ("cell", "*", "y"): [5.0, 7.0]}
    keys = [(("cell", "a", "x"), ("cell", "*", "x")), (("cell", "b", "x"), ("cell", "*", "x")),
            (("cell", "b", "y"), ("cell", "*", "y")), (("cell", "b", "z"), ("cell", "*", "z"))]
    assert job_seconds(keys, known) == [20.0, 25.0, 6.0, None]
    assert wall_seconds([3, 1, 1, 1], 2) == 3 and wall_seconds([1, 1, 4], 2) == 5
    assert wall_seconds([2, 2], 1) == 4 and wall_seconds([], 2) == 0


def test_a_killed_sweep_resumes_without_redoing_finished_cells(tmp_path):
    toml = tiny_sweep(tmp_path, ["ceil", "hg_dagger"])
    directory = tmp_path / "sw"
    command = [sys.executable, "-m", "aia_engine.cli", "bench", "sweep", str(toml), "--dir",
               str(directory), "--workers", "1", "--eval-workers", "1"]
    ids = [c.id for c in load_sweep(str(toml)).cells]
    results = [directory / "cells" / i / "result.json" for i in ids]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 240
    while not any(r.exists() for r in results):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stdout.read()
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = {r: (r.read_bytes(), r.stat().st_mtime_ns) for r in results if r.exists()}
    assert len(finished) < len(results), "the sweep ended before it could be killed"
    time.sleep(0.5)  # its worker dies with it (and would otherwise hold a session lock)
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    for r, before in finished.items():
        assert (r.read_bytes(), r.stat().st_mtime_ns) == before
        assert f"skipped {r.parent.relative_to(directory / 'cells')} (finished earlier)" in rerun.stdout
    assert all(r.exists() for r in results)
    for i in ids:
        events = read_journal(directory / "cells" / i / "session" / "journal.jsonl").events
        keys = [(e["event"], e.get("round"), e.get("index")) for e in events]
        assert len(keys) == len(set(keys)), f"{i}: an event was journaled twice"
        assert events[-1]["event"] == "finished"


def test_ray_executor_computes_what_the_local_one_does(tiny_local, tmp_path):
    pytest.importorskip("ray")
    import torch

    from aia_engine.policy.checkpoint import load_checkpoint

    toml, local, _ = tiny_local
    ray_dir = tmp_path / "ray"
    assert sweep_cli(toml, ray_dir, "--executor", "ray", "--workers", "2") == 0
    for cell in load_sweep(str(toml)).cells:
        a, b = (json.loads((d / "cells" / cell.id / "result.json").read_text()) for d in (local, ray_dir))
        assert [r["success_rate"] for r in a["rounds"]] == [r["success_rate"] for r in b["rounds"]]
        assert [r["stage_rates"] for r in a["rounds"]] == [r["stage_rates"] for r in b["rounds"]]
        if "same_configuration_as" in a:
            continue
        # The same weights, bit for bit: where a cell runs does not change what it learns.
        final = f"checkpoints/round_{a['final_round']:02d}.safetensors"
        wa, wb = (load_checkpoint(d / "cells" / cell.id / "session" / final).policy.state_dict()
                  for d in (local, ray_dir))
        assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_ray_executor_missing_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails, as when it is not installed
    assert sweep_cli(Path("quick"), tmp_path / "sw", "--executor", "ray") == 1
    assert "pip install 'aia-studio[ray]'" in capsys.readouterr().err


# -- the report ----------------------------------------------------------------------------

STAGES = ["correct trajectory", "approach button", "press correctly"]


def synthetic_sweep(directory: Path, name: str = "demo", description: str = "") -> None:
    """A sweep directory holding results with known success rates (no simulation)."""
    finals = {  # (task, method) -> final success per seed 0, 1, 2
        ("push_button", "bc"): [0.1, 0.2, 0.3],
        ("push_button", "ceil"): [0.2, 0.4, 0.6],
        ("push_button", "aia"): [0.5, 0.7, 0.9],
        ("close_microwave", "bc"): [0.5, 0.5, 0.5],
        ("close_microwave", "ceil"): [0.6, 0.8, 0.7],
        ("close_microwave", "aia"): [0.5, 0.6, 0.7],
    }
    cells = []
    for (task, method), rates in finals.items():
        for seed, final in enumerate(rates):
            settings = {"demos": 20, "eval_episodes": 50, "pretrain_updates": 500}
            if method != "bc":
                settings.update(rounds=2, episodes_per_round=10, teacher="typical", finetune_epochs=15)
            cell = {"id": f"{task}/{method}/s{seed}", "task": task, "method": method, "seed": seed,
                    "settings": settings}
            cells.append(cell)
            bc = finals[(task, "bc")][seed]
            path = [bc] if method == "bc" else [bc, (bc + final) / 2, final]
            rounds = [
                {"round": r, "success_rate": v, "stage_names": STAGES, "stage_rates": [1.0, (1 + v) / 2, v],
                 "eval_episodes": 50, "interventions_per_episode": 1.0 if r else 0.0,
                 "mean_length": 100.0 + 10 * r, "alpha": 0.5 if r else 1.0, "teaching_success": v,
                 "counts": {"n_pos": 40, "n_neg": 10 * seed, "n_cor": 10 * r}, "f_cor": r / (4 + seed)}
                for r, v in enumerate(path)
            ]
            result = {**cell, "rounds": rounds, "final_round": len(path) - 1, "work": cell["id"]}
            (directory / "cells" / cell["id"]).mkdir(parents=True)
            (directory / "cells" / cell["id"] / "result.json").write_text(json.dumps(result))
    missing = {"id": "push_button/eva/s0", "task": "push_button", "method": "eva", "seed": 0,
               "settings": {"demos": 20, "rounds": 2}}
    manifest = {"name": name, "description": description, "source": "test", "report": {"stages": True},
                "cells": [*cells, missing]}
    (directory / "sweeps").mkdir(parents=True)
    (directory / "sweeps" / f"{name}.json").write_text(json.dumps(manifest))


PAPER_FILE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "paper_results.json"
PAPER = json.loads(PAPER_FILE.read_text()) if PAPER_FILE.exists() else None


def test_report_means_intervals_and_verdicts_are_exact(tmp_path):
    synthetic_sweep(tmp_path)
    page = collect_pages([tmp_path])[0]
    data = aggregate(page, PAPER)
    rows = {(r["task"], r["label"], r["round"]): r for r in data["rows"]}
    ceil = rows[("push_button", "ceil", 2)]
    # Student t with 2 degrees of freedom (4.303) over three seeds: 0.4 +- 4.303 * 0.2 / sqrt(3).
    assert ceil["mean"] == pytest.approx(0.4) and ceil["seeds"] == [0, 1, 2]
    assert ceil["interval95"] == pytest.approx([0.0, 0.4 + 4.303 * 0.2 / 3**0.5])  # clipped below at 0
    aia = rows[("push_button", "aia", 2)]
    assert aia["mean"] == pytest.approx(0.7)
    assert aia["interval95"] == pytest.approx([0.7 - 4.303 * 0.2 / 3**0.5, 1.0])  # clipped above at 1
    assert aia["stage_means"] == pytest.approx([1.0, 0.85, 0.7])
    # The first stage is 100% at every seed: its interval keeps the seeds' sampling error over
    # 50 episodes (51 of 52 with one success and one failure added), clipped above at 1.
    se = (51 / 52 * (1 / 52) / 52) ** 0.5
    assert aia["stage_intervals"][0] == pytest.approx([1.0 - 4.303 * se / 3**0.5, 1.0])
    assert rows[("push_button", "ceil", 1)]["mean"] == pytest.approx(0.3)  # halfway from BC, per seed
    assert data["columns"] == [["bc-20", 0], ["ceil", 2], ["aia", 2]]
    assert data["cells"] == {"total": 19, "preset_total": None, "finished": 18, "missing": ["push_button/eva/s0"]}
    verdicts = {c["task"]: c for c in data["aia_vs_ceil"]}
    assert verdicts["push_button"]["differences"] == pytest.approx([0.3, 0.3, 0.3])
    # Three seeds that agree exactly: the spread is the seeds' own sampling error over 50
    # episodes each (one success and one failure added per rate), not zero.
    def error(a, b):
        pa, pb = (50 * a + 1) / 52, (50 * b + 1) / 52
        return pa * (1 - pa) / 52 + pb * (1 - pb) / 52
    floor = ((error(0.5, 0.2) + error(0.7, 0.4) + error(0.9, 0.6)) / 3) ** 0.5
    half = 4.303 * floor / 3**0.5
    assert verdicts["push_button"]["interval95"] == pytest.approx([0.3 - half, 0.3 + half])
    assert verdicts["close_microwave"]["mean_difference"] == pytest.approx(-0.1)
    # What teaching added: CEIL's last round minus its round 0 (BC's 10, 20, 30%) per seed.
    gains = {(g["task"], g["label"]): g for g in data["teaching_gains"]}
    assert set(gains) == {(t, m) for t in ("push_button", "close_microwave") for m in ("ceil", "aia")}
    ceil_gain = gains[("push_button", "ceil")]
    assert ceil_gain["differences"] == pytest.approx([0.1, 0.2, 0.3])
    assert ceil_gain["round_0"] == pytest.approx(0.2) and ceil_gain["last_round"] == pytest.approx(0.4)
    assert ceil_gain["interval95"] == pytest.approx([0.2 - 4.303 * 0.1 / 3**0.5, 0.2 + 4.303 * 0.1 / 3**0.5])
    write_report([page], tmp_path / "out", PAPER)
    text = (tmp_path / "out" / "demo.md").read_text()
    assert ("push_button: AIA 70%, CEIL 40%: +30 (95% interval +8 to +52; by seed +30, +30, +30) "
            "over 3 seeds; AIA is better than CEIL here.") in text
    assert "| push_button | ceil | 20% | 40% | +20 | +10, +20, +30 | -5 to +45 | no difference to tell at 3 seeds |" in text
    assert "| push_button | aia | 20% | 70% | +50 | +40, +50, +60 | +25 to +75 | better than not teaching |" in text
    assert "close_microwave: AIA 60%, CEIL 70%: -10" in text and "AIA does not beat CEIL here" in text
    if PAPER:
        # The paper beside ours: Table I's CEIL after 2 rounds, BC-20, Fig. 7's AIA, Table II.
        assert ceil["paper"] == 77 and rows[("push_button", "bc-20", 0)]["paper"] == 25 and aia["paper"] == 88
        assert "40% (0%–90%) · paper 77% (-37)" in text  # ours minus the paper's, in points
        assert aia["paper_stages"] == [
            ["correct trajectory", 100], ["approach button", 100], ["press correctly", 96],
        ]
    # How the teaching went, after the last round: means over seeds 0, 1, 2.
    teaching = aia["teaching"]
    assert teaching["n_cor"] == pytest.approx(20) and teaching["n_neg"] == pytest.approx(10)
    assert teaching["f_cor"] == pytest.approx((2 / 4 + 2 / 5 + 2 / 6) / 3)
    assert teaching["alpha"] == pytest.approx(0.5) and teaching["teaching_success"] == pytest.approx(0.7)
    assert rows[("push_button", "bc-20", 0)]["teaching"] is None
    assert "| push_button | aia | 100 → 120 | 1.0 | 20 | 10 | 0.41 | 0.50 | 70% |" in text
    # Evaluation lengths per method and round (the synthetic rounds run 100, 110, 120 steps).
    assert "| push_button | ceil | 100 | 110 | 120 |" in text and "| push_button | bc-20 | 100 | – | – |" in text
    assert "## Cumulative stage success (Table II form)" in text
    assert "push_button/eva/s0" in text.split("## Cells not finished")[1]


def test_report_sets_teaching_against_more_demonstrations(tmp_path):
    # Table I's question: CEIL on 20 demonstrations after its last round against BC on 100.
    finals = {("bc", 20): [0.1, 0.2, 0.3], ("bc", 100): [0.8, 0.9, 1.0], ("ceil", 20): [0.2, 0.4, 0.6]}
    cells = []
    for (method, demos), rates in finals.items():
        for seed, final in enumerate(rates):
            cell = {"id": f"push_button/{method}-{demos}/s{seed}", "task": "push_button", "method": method,
                    "seed": seed, "settings": {"demos": demos, "eval_episodes": 50}}
            cells.append(cell)
            path = [final] if method == "bc" else [finals[("bc", 20)][seed], final]
            rounds = [{"round": r, "success_rate": v, "stage_names": STAGES, "stage_rates": [1.0, v, v],
                       "eval_episodes": 50} for r, v in enumerate(path)]
            (tmp_path / "cells" / cell["id"]).mkdir(parents=True)
            (tmp_path / "cells" / cell["id"] / "result.json").write_text(
                json.dumps({**cell, "rounds": rounds, "final_round": len(path) - 1}))
    (tmp_path / "sweeps").mkdir()
    (tmp_path / "sweeps" / "t1.json").write_text(json.dumps({"name": "t1", "cells": cells}))
    page = collect_pages([tmp_path])[0]
    data = aggregate(page, None)
    [c] = data["teaching_vs_demos"]  # BC-20 has no more demonstrations than CEIL: no row
    assert (c["a"], c["b"], c["a_demos"], c["b_demos"]) == ("ceil", "bc-100", 20, 100)
    assert c["differences"] == pytest.approx([-0.6, -0.5, -0.4])
    half = 4.303 * 0.1 / 3**0.5  # the seeds' spread (0.1) is above their sampling error
    assert c["interval95"] == pytest.approx([-0.5 - half, -0.5 + half])
    write_report([page], tmp_path / "out", None)
    text = (tmp_path / "out" / "t1.md").read_text()
    assert ("| push_button | ceil (20) − bc-100 | 40% | 90% | -50 | -60, -50, -40 | -75 to -25 | – | "
            "more demonstrations beat teaching |") in text
    if PAPER:  # the paper's CEIL after one round (59%) minus its BC-100 (50%)
        write_report([page], tmp_path / "paper", PAPER)
        assert "| -75 to -25 | +9 | more demonstrations" in (tmp_path / "paper" / "t1.md").read_text()
    # A sweep with one number of demonstrations has no such section.
    synthetic_sweep(tmp_path / "t2")
    assert aggregate(collect_pages([tmp_path / "t2"])[0], None)["teaching_vs_demos"] == []
    write_report(collect_pages([tmp_path / "t2"]), tmp_path / "out2", None)
    assert "## Teaching against more demonstrations" not in (tmp_path / "out2" / "demo.md").read_text()


def test_report_sets_each_variant_against_aias_own_setting(tmp_path):
    # Fig. 6b's question: aia-trunc-10 is AIA's setting (its results copied from the aia
    # cells); every other variant is set against it, paired by seed.
    finals = {"aia-trunc-0": [0.2, 0.3, 0.4], "aia-trunc-10": [0.5, 0.6, 0.7], "aia-trunc-15": [0.5, 0.7, 0.6]}
    cells = []
    for method, rates in finals.items():
        for seed, final in enumerate(rates):
            cell = {"id": f"push_button/{method}/s{seed}", "task": "push_button", "method": method,
                    "seed": seed, "settings": {"demos": 20, "eval_episodes": 50, "rounds": 1}}
            cells.append(cell)
            rounds = [{"round": r, "success_rate": v, "stage_names": STAGES, "stage_rates": [1.0, v, v],
                       "eval_episodes": 50} for r, v in enumerate([0.3, final])]
            result = {**cell, "rounds": rounds, "final_round": 1}
            if method == "aia-trunc-10":
                result["same_configuration_as"] = f"push_button/aia/s{seed}"
            (tmp_path / "cells" / cell["id"]).mkdir(parents=True)
            (tmp_path / "cells" / cell["id"] / "result.json").write_text(json.dumps(result))
    (tmp_path / "sweeps").mkdir()
    (tmp_path / "sweeps" / "fig6b.json").write_text(json.dumps({"name": "fig6b", "cells": cells}))
    page = collect_pages([tmp_path])[0]
    data = aggregate(page, None)
    assert [(c["a"], c["b"]) for c in data["against_aia"]] == [
        ("aia-trunc-0", "aia-trunc-10"), ("aia-trunc-15", "aia-trunc-10"),
    ]
    low, high = data["against_aia"]
    assert low["differences"] == pytest.approx([-0.3, -0.3, -0.3])
    assert high["differences"] == pytest.approx([0.0, 0.1, -0.1]) and high["mean_difference"] == pytest.approx(0)
    write_report([page], tmp_path / "out", None)
    text = (tmp_path / "out" / "fig6b.md").read_text()
    assert "each variant minus aia-trunc-10 (AIA's own setting" in text
    assert "| push_button | aia-trunc-0 | 30% | 60% | -30 | -30, -30, -30 |" in text
    assert text.split("| push_button | aia-trunc-0 |")[1].split("\n")[0].endswith("| worse than AIA's setting |")
    assert "| push_button | aia-trunc-15 | 60% | 60% | +0 | +0, +10, -10 |" in text
    assert "| no difference to tell at 3 seeds |" in text.split("| push_button | aia-trunc-15 | 60% | 60%")[1].split("\n")[0]
    # A sweep with AIA itself (Table II, Fig. 7) and none of its settings renamed has no such section.
    synthetic_sweep(tmp_path / "t2")
    assert aggregate(collect_pages([tmp_path / "t2"])[0], None)["against_aia"] == []
    write_report(collect_pages([tmp_path / "t2"]), tmp_path / "out2", None)
    assert "## Against AIA's own setting" not in (tmp_path / "out2" / "demo.md").read_text()


def test_report_sets_each_teacher_against_aias_own_cells(tmp_path):
    # The teacher comparison: the typical teacher's cells are AIA's own (no setting overridden,
    # ids task/aia/sSEED), labelled by the teacher beside the expert's and novice's.
    finals = {"expert": [0.6, 0.7, 0.8], "typical": [0.5, 0.6, 0.7], "novice": [0.1, 0.2, 0.3]}
    cells = []
    for teacher, rates in finals.items():
        for seed, final in enumerate(rates):
            own = teacher == "typical"
            cell = {"id": f"push_button/aia/s{seed}" + ("" if own else f"-{teacher}"), "task": "push_button",
                    "method": "aia", "seed": seed,
                    "settings": {"demos": 20, "eval_episodes": 50, "rounds": 1, "teacher": teacher}}
            cells.append(cell)
            rounds = [{"round": r, "success_rate": v, "stage_names": STAGES, "stage_rates": [1.0, v, v],
                       "eval_episodes": 50} for r, v in enumerate([0.3, final])]
            (tmp_path / "cells" / cell["id"]).mkdir(parents=True)
            (tmp_path / "cells" / cell["id"] / "result.json").write_text(
                json.dumps({**cell, "rounds": rounds, "final_round": 1}))
    (tmp_path / "sweeps").mkdir()
    (tmp_path / "sweeps" / "teachers.json").write_text(json.dumps({"name": "teachers", "cells": cells}))
    data = aggregate(collect_pages([tmp_path])[0], None)
    assert [(c["a"], c["b"]) for c in data["against_aia"]] == [
        ("aia (teacher expert)", "aia (teacher typical)"), ("aia (teacher novice)", "aia (teacher typical)"),
    ]
    expert, novice = data["against_aia"]
    assert expert["differences"] == pytest.approx([0.1, 0.1, 0.1])
    assert novice["differences"] == pytest.approx([-0.4, -0.4, -0.4])


def test_report_escapes_text_and_its_svgs_are_well_formed(tmp_path):
    name = 'x<y>&"z"'
    synthetic_sweep(tmp_path, name=name, description="a <b>bold</b> | [link](http://e) *claim*")
    written = write_report(collect_pages([tmp_path]), tmp_path / "out", PAPER)
    names = sorted(p.name for p in written)
    assert names == ["x-y-z-heatmap.svg", "x-y-z-rounds.svg", "x-y-z.json", "x-y-z.md"]
    markdown = (tmp_path / "out" / "x-y-z.md").read_text()
    assert "<b>" not in markdown and "\\<b\\>bold\\</b\\> \\| \\[link\\](http://e) \\*claim\\*" in markdown
    heatmap = ET.parse(tmp_path / "out" / "x-y-z-heatmap.svg").getroot()
    assert heatmap.find(f"{SVG}title").text.startswith(name)
    numbers = [t.text for t in heatmap.iter(f"{SVG}text")]
    assert "70" in numbers and "40" in numbers  # push_button AIA and CEIL, in percent
    rects = [r for r in heatmap.iter(f"{SVG}rect")]
    assert len(rects) == 1 + 2 * 3 + 10  # background, tasks x columns, colour bar
    curves = ET.parse(tmp_path / "out" / "x-y-z-rounds.svg").getroot()
    assert len(list(curves.iter(f"{SVG}polyline"))) == 2 * 2  # CEIL and AIA on two tasks; BC is a level
    # An underscore is escaped only where it could start or end emphasis.
    assert md("a|b_c _d_") == "a\\|b_c \\_d\\_"


def test_labels_name_what_varies_within_a_method():
    cells = [
        {"id": "a", "method": "bc", "settings": {"demos": 10}},
        {"id": "b", "method": "bc", "settings": {"demos": 20}},
        {"id": "c", "method": "aia", "settings": {"demos": 20, "teacher": "expert"}},
        {"id": "d", "method": "aia", "settings": {"demos": 20, "teacher": "novice"}},
        {"id": "e", "method": "ceil", "settings": {"demos": 20, "teacher": "novice"}},
    ]
    assert cell_labels(cells) == {"a": "bc-10", "b": "bc-20", "c": "aia (teacher expert)",
                                  "d": "aia (teacher novice)", "e": "ceil"}


def test_a_report_says_when_a_run_covered_only_part_of_its_preset(tmp_path):
    from aia_engine.bench.sweep.config import preset_size

    assert preset_size("preset quick") == 12 and preset_size("preset table2") == 54
    assert preset_size("test") is None and preset_size("preset no-such") is None
    # A manifest written now records its preset's size; one archived by code that did not gets
    # it from the preset as this code defines it; one that has it keeps it, so a preset changed
    # since (15 cells then) does not change what the report says of an earlier run.
    store = SweepStore(tmp_path / "run")
    store.write_manifest(load_sweep("table2", Overrides(tasks=("push_button",), seeds=(0,))))
    assert json.loads(store.manifest_path("table2").read_text())["preset_cells"] == 54
    synthetic_sweep(tmp_path / "old")
    manifest = tmp_path / "old" / "sweeps" / "demo.json"
    data = json.loads(manifest.read_text())
    manifest.write_text(json.dumps({**data, "source": "preset table2"}))
    SweepStore(tmp_path / "old").archive(tmp_path / "archive")
    assert json.loads((tmp_path / "archive" / "sweeps" / "demo.json").read_text())["preset_cells"] == 54
    manifest.write_text(json.dumps({**data, "source": "preset table2", "preset_cells": 15}))
    SweepStore(tmp_path / "old").archive(tmp_path / "archive")
    assert json.loads((tmp_path / "archive" / "sweeps" / "demo.json").read_text())["preset_cells"] == 15
    write_report(collect_pages([tmp_path / "archive"]), tmp_path / "out", None)
    assert "preset table2, run for 19 of its 15 cells" in (tmp_path / "out" / "demo.md").read_text()
    # A manifest that records no size says nothing of one.
    manifest.write_text(json.dumps({**data, "source": "preset table2"}))
    write_report(collect_pages([tmp_path / "old"]), tmp_path / "out", None)
    assert "preset table2);" in (tmp_path / "out" / "demo.md").read_text()


def test_a_sweep_run_a_few_tasks_at_a_time_keeps_the_cells_of_earlier_runs():
    def cell(task, seed, method="aia", episodes=50):
        return {"id": f"{task}/{method}/s{seed}", "task": task, "method": method, "seed": seed,
                "settings": {"eval_episodes": episodes}}

    earlier = [cell("a", 0), cell("a", 0, "bc"), cell("b", 0)]
    # Other tasks, seeds or methods extend the sweep; a repeated id is replaced.
    assert merged_cells(earlier, [cell("c", 0), cell("a", 1), cell("a", 0)]) == [
        cell("a", 0), cell("a", 0, "bc"), cell("b", 0), cell("c", 0), cell("a", 1)]
    # A changed setting is a changed sweep: that method's cells with the old value are dropped.
    assert merged_cells(earlier, [cell("c", 0, episodes=10)]) == [
        cell("a", 0, "bc"), cell("c", 0, episodes=10)]
    assert merged_cells([], [cell("a", 0)]) == [cell("a", 0)]


def test_demonstrations_cost_what_recording_them_took_not_a_stop_before_it(tmp_path):
    from aia_engine.bench.sweep.cost import session_phases

    def journal(name, events):
        path = tmp_path / name
        path.write_text("".join(json.dumps(e) + "\n" for e in events))
        return path

    # Created, then a stop of 25,000 s before recording; one more stop after the second demonstration.
    saved = [{"event": "created", "time": 0.0}] + [
        {"event": "demo_saved", "index": i, "time": t}
        for i, t in enumerate([25000.0, 25002.0, 25005.0, 30000.0, 30002.0])]
    assert session_phases(journal("old.jsonl", saved))["demos"] == 5 * 2.5  # median of 2, 3, 4995, 2
    # A journal whose demonstrations record their own seconds is read as it says.
    own = [dict(e, seconds=1.5) if e["event"] == "demo_saved" else e for e in saved]
    assert session_phases(journal("new.jsonl", own))["demos"] == 5 * 1.5
    # One demonstration and nothing to compare it with: its time from the event before it.
    one = saved[:2] + [{"event": "finished", "time": 25010.0}]
    assert session_phases(journal("one.jsonl", one))["demos"] == 25000.0
    assert session_phases(journal("none.jsonl", saved[:1]))["demos"] == 0.0


def test_costs_count_each_phase_once_where_it_ran(tiny_local, tmp_path, capsys):
    from aia_engine.bench.sweep.cost import PHASES, sweep_costs

    _, directory, _ = tiny_local
    assert main(["bench", "cost", str(directory), "--json", str(tmp_path / "cost.json")]) == 0
    said = capsys.readouterr().out
    assert "median base bc (n=1)" in said and "median cell ceil (n=1)" in said
    assert json.loads((tmp_path / "cost.json").read_text()) == sweep_costs(directory)
    assert main(["bench", "cost", str(tmp_path / "nothing")]) != 0
    costs = sweep_costs(directory)
    assert sorted(costs["median_base"]) == ["aia", "bc"] and costs["median_base"]["bc"]["n"] == 1
    # aia-trunc-10's result is a copy of AIA's: no session, no cost of its own.
    assert sorted(c["method"] for c in costs["cells"].values()) == ["aia", "bc", "ceil"]
    for base in costs["bases"].values():
        assert base["pretraining"] > 0 and base["evaluation"] > 0
        assert base["teaching"] == base["retraining"] == 0
    # The first base records the demonstrations; the second copies them from the work cache,
    # which costs a fraction of recording them.
    copied, recorded = sorted(base["demos"] for base in costs["bases"].values())
    assert recorded > 0 and copied < recorded / 2
    for cell in costs["cells"].values():
        # Round 0 is the base's: a cell never pays for it again.
        assert cell["demos"] == cell["pretraining"] == 0
        if cell["method"] != "bc":
            # (an evaluation copied from the work cache costs next to nothing here)
            assert cell["teaching"] > 0 and cell["retraining"] > 0 and cell["evaluation"] >= 0
    assert costs["total_seconds"] == pytest.approx(
        sum(sum(v[k] for k in PHASES) for v in [*costs["bases"].values(), *costs["cells"].values()]), abs=0.5)
