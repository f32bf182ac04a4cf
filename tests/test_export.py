"""Session export: every format from a real session, untrusted text escaped, bad input refused."""

import csv
import json
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

from aia_engine.data.episode import load_episode
from aia_engine.data.episode_table import EPISODE_COLUMNS
from aia_engine.data.export import (
    FORMATS,
    ExportError,
    export_command,
    export_session,
    summarise_session,
)
from aia_engine.data.journal import read_journal
from aia_engine.data.labels import Feedback
from aia_engine.errors import AiaError
from aia_engine.render.session import csv_columns

TINY = [
    "--task",
    "push_button",
    "--method",
    "aia",
    "--rounds",
    "1",
    "--episodes-per-round",
    "2",
    "--demos",
    "2",
    "--eval-episodes",
    "2",
    "--workers",
    "1",
    "--pretrain-updates",
    "2",
    "--finetune-epochs",
    "1",
]
STAGES = ("correct trajectory", "approach button", "press correctly")
HOSTILE_NAME = "<script>alert(1)</script>\x1b[31mred | [link](javascript:x)"
HOSTILE_TEACHER = "<img src=x onerror=alert(1)>\x1b]0;pwned\x07 & more"


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    """One real, finished tiny session (round 0 and one teaching round of two episodes)."""
    path = tmp_path_factory.mktemp("export") / "tiny"
    run = subprocess.run(
        [sys.executable, "-m", "aia_engine.cli", "run", *TINY, "--session", str(path)],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    return path


def copy_session(session: Path, to: Path) -> Path:
    shutil.copytree(session, to, ignore=shutil.ignore_patterns("*.safetensors", "export"))
    return to


def events(session: Path) -> list[dict]:
    return read_journal(session / "journal.jsonl").events


def keep_journal_until(session: Path, keep) -> None:
    """Cut the journal after the last event ``keep`` accepts, as a stopped session leaves it."""
    lines = (session / "journal.jsonl").read_bytes().splitlines(keepends=True)
    kept = [i for i, line in enumerate(lines) if keep(json.loads(line))]
    (session / "journal.jsonl").write_bytes(b"".join(lines[: kept[-1] + 1]))


class Tags(HTMLParser):
    """Start and end tags and attributes, checking that every non-void element is closed."""

    VOID = frozenset(
        {
            "meta",
            "br",
            "hr",
            "img",
            "input",
            "link",
            "col",
            "area",
            "base",
            "source",
            "wbr",
            "path",
            "rect",
            "line",
        }
    )

    def __init__(self):
        super().__init__()
        self.open, self.seen, self.attributes = [], [], []

    def handle_starttag(self, tag, attrs):
        self.seen.append(tag)
        self.attributes += attrs
        if tag not in self.VOID:
            self.open.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.seen.append(tag)
        self.attributes += attrs

    def handle_endtag(self, tag):
        if tag not in self.VOID:
            assert self.open and self.open[-1] == tag, f"</{tag}> closes {self.open[-1:]}"
            self.open.pop()


def test_markdown_has_settings_success_stage_table_and_effort(session):
    text = export_session(session, "md").read_text()
    assert (session / "export" / "summary.md").is_file()
    assert (
        "| stage | round 0 | round 1 |" in text
    )  # Table II form: stages as rows, rounds as columns
    for stage in STAGES:
        assert re.search(rf"^\| {stage} \| \d+% \| \d+% \|$", text, re.MULTILINE), stage
    assert re.search(r"^\| task success \| \d+% \| \d+% \|$", text, re.MULTILINE)
    for setting in (
        "| task | push_button |",
        "| seed | 0 |",
        "| episodes per round | 2 |",
        "| evaluation episodes | 2 |",
        "| delay_truncation | 10 |",
        "| reaction_steps | 6 |",
    ):
        assert setting in text, setting
    assert "Unfinished" not in text

    saved = [e for e in events(session) if e["event"] == "episode_saved"]
    idle = sum(
        int(np.sum(load_episode(session / e["file"], frames=False).feedback == Feedback.IDLE))
        for e in saved
    )
    n_cor = sum(e["n_cor"] for e in saved)
    interventions = sum(e["interventions"] for e in saved)
    total = next(line for line in text.splitlines() if line.startswith("| total | 2 |"))
    cells = [c.strip() for c in total.strip("|").split("|")]
    assert cells[:3] == ["total", "2", str(interventions)]
    assert cells[4:7] == [
        str(n_cor),
        str(sum(e["n_neg"] for e in saved)),
        str(sum(e["n_pos"] for e in saved)),
    ]
    assert cells[7:9] == [str(idle), f"{(n_cor + idle) / 20:.1f}"]


def test_html_is_self_contained_with_inline_svg_charts(session):
    text = export_session(session, "html").read_text()
    tags = Tags()
    tags.feed(text)
    tags.close()
    assert tags.open == []  # every element closed
    assert tags.seen.count("svg") == 3 and "table" in tags.seen  # success, stages, loss
    assert "script" not in tags.seen and "img" not in tags.seen and "link" not in tags.seen
    assert not [value for key, value in tags.attributes if key in ("src", "href")]
    assert "http://" not in text.replace("http://www.w3.org/2000/svg", "")
    assert "https://" not in text
    for svg in re.findall(r"<svg.*?</svg>", text, re.DOTALL):
        ElementTree.fromstring(svg)  # well-formed XML, as an SVG must be
    assert "Success per round with 95% intervals" in text
    for stage in STAGES:
        assert stage in text


def test_hostile_names_and_teacher_text_are_escaped_everywhere(session, tmp_path):
    hostile = copy_session(session, tmp_path / "<b>bold</b>\x1b[2J")
    description = json.loads((hostile / "session.json").read_text())
    description["spec"]["name"] = HOSTILE_NAME
    description["teacher"]["description"] = HOSTILE_TEACHER
    (hostile / "session.json").write_text(json.dumps(description))

    files = {fmt: export_session(hostile, fmt) for fmt in FORMATS}
    for fmt, path in files.items():
        raw = path.read_bytes()
        assert b"\x1b" not in raw and b"\x07" not in raw, fmt
    page = files["html"].read_text()
    assert not re.search(r"<(script|img|b)\b", page)
    assert "&lt;script&gt;alert(1)&lt;/script&gt;\\x1b[31mred" in page
    assert "&lt;img src=x onerror=alert(1)&gt;\\x1b]0;pwned\\x07 &amp; more" in page
    assert "&lt;b&gt;bold&lt;/b&gt;\\x1b[2J" in page
    tags = Tags()
    tags.feed(page)
    assert "script" not in tags.seen and "b" not in tags.seen

    markdown = files["md"].read_text()
    assert r"\<script\>alert(1)\</script\>\\x1b\[31mred \| \[link\](javascript:x)" in markdown
    assert not re.search(r"(?<!\\)<", markdown)  # every < is a literal \<, never raw HTML
    assert (
        json.loads(files["json"].read_text())["session"]["name"] == HOSTILE_NAME
    )  # the data, intact

    message = export_command(hostile, "md", None)
    assert "\x1b" not in message and "\\x1b[2J" in message


def test_json_is_the_summary_and_round_trips(session):
    data = json.loads(export_session(session, "json").read_text())
    assert data == summarise_session(session)
    evaluated = {e["round"]: e for e in events(session) if e["event"] == "evaluated"}
    assert [r["round"] for r in data["rounds"]] == [0, 1]
    for r in data["rounds"]:
        assert r["status"] == "evaluated"
        assert r["success_rate"] == evaluated[r["round"]]["success_rate"]
        assert r["interval95"] == evaluated[r["round"]]["interval95"]
        assert r["eval_episodes"] == 2 and len(r["stage_rates"]) == 3
    assert data["stage_names"] == list(STAGES)
    assert data["session"]["finished"] is True and data["session"]["rounds_planned"] == 1
    assert (
        data["settings"]["method"]["name"] == "aia"
        and data["settings"]["teacher"]["name"] == "typical"
    )
    assert set(data["settings"]["versions"]) >= {"aia", "python", "numpy", "torch"}
    assert (
        data["rounds"][0]["effort"]["episodes"] == 0
        and data["rounds"][1]["effort"]["episodes"] == 2
    )
    assert data["total"]["effort"]["episodes"] == 2 and data["warnings"] == []


def test_csv_has_one_row_per_round_with_the_documented_columns(session):
    with export_session(session, "csv").open(newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    assert reader.fieldnames == csv_columns(list(STAGES))
    assert [row["round"] for row in rows] == ["0", "1"]
    summary = summarise_session(session)
    for row, r in zip(rows, summary["rounds"]):
        assert float(row["success_rate"]) == r["success_rate"]
        assert float(row["stage:approach button"]) == r["stage_rates"][1]
        assert int(row["n_cor"]) == r["effort"]["n_cor"]
        assert float(row["teacher_seconds"]) == r["effort"]["teacher_seconds"]
    assert rows[0]["alpha"] == "" and rows[0]["interventions_per_episode"] == ""  # round 0: none


def test_out_path_file_directory_and_missing_parent(session, tmp_path):
    assert export_session(session, "csv", tmp_path / "r.csv") == tmp_path / "r.csv"
    assert export_session(session, "json", tmp_path) == tmp_path / f"{session.name}.json"
    with pytest.raises(ExportError, match="does not exist"):
        export_session(session, "md", tmp_path / "nowhere" / "r.md")
    message = export_command(session, "html", tmp_path / "page.html")
    assert message.startswith(f"wrote {tmp_path / 'page.html'} (html") and "finished" in message


def test_unknown_format_lists_the_valid_ones(session, tmp_path):
    with pytest.raises(
        ExportError, match=r"unknown export format 'pdf'; valid formats: md, html, json, csv"
    ):
        export_session(session, "pdf", tmp_path / "x.pdf")
    assert not (tmp_path / "x.pdf").exists()


def test_a_directory_that_is_not_a_session_is_refused_naming_it(tmp_path):
    with pytest.raises(AiaError, match=re.escape(f"{tmp_path} is not a session directory")):
        export_session(tmp_path, "md")
    with pytest.raises(AiaError, match="is not a directory"):
        export_session(tmp_path / "missing", "md")
    assert not (tmp_path / "export").exists()


def test_a_damaged_journal_is_refused_naming_the_line(session, tmp_path):
    broken = copy_session(session, tmp_path / "broken")
    lines = (broken / "journal.jsonl").read_text().splitlines(keepends=True)
    (broken / "journal.jsonl").write_text("".join([*lines[:3], "{not json\n", *lines[3:]]))
    with pytest.raises(
        AiaError, match=re.escape(f"{broken / 'journal.jsonl'}: line 4 is not valid JSON")
    ):
        export_session(broken, "html")

    evaluated = next(i for i, line in enumerate(lines) if '"evaluated"' in line)
    event = json.loads(lines[evaluated])
    event["success_rate"] = "high"
    lines[evaluated] = json.dumps(event) + "\n"
    (broken / "journal.jsonl").write_text("".join(lines))
    with pytest.raises(
        ExportError,
        match=rf"line {evaluated + 1} \('evaluated' event\) has no valid 'success_rate'",
    ):
        summarise_session(broken)
    (broken / "journal.jsonl").unlink()
    with pytest.raises(AiaError, match="no journal"):
        export_session(broken, "json")


def test_unfinished_session_exports_what_it_has(session, tmp_path):
    stopped = copy_session(session, tmp_path / "stopped")
    keep_journal_until(stopped, lambda e: e["event"] == "trained" and e["round"] == 1)
    summary = summarise_session(stopped)
    assert summary["session"]["finished"] is False and summary["session"]["rounds_evaluated"] == [0]
    assert [(r["round"], r["status"]) for r in summary["rounds"]] == [
        (0, "evaluated"),
        (1, "trained"),
    ]
    assert (
        summary["rounds"][1]["success_rate"] is None
        and summary["rounds"][1]["effort"]["episodes"] == 2
    )
    markdown = export_session(stopped, "md").read_text()
    assert "**Unfinished session" in markdown and "| stage | round 0 |" in markdown
    assert "| 1 | trained | – | – |" in markdown
    with export_session(stopped, "csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [row["status"] for row in rows] == ["evaluated", "trained"] and rows[1][
        "success_rate"
    ] == ""
    assert "Unfinished session" in export_session(stopped, "html").read_text()

    keep_journal_until(stopped, lambda e: e["event"] == "episode_saved" and e["index"] == 0)
    summary = summarise_session(stopped)
    assert (
        summary["rounds"][1]["status"] == "teaching"
        and summary["rounds"][1]["effort"]["episodes"] == 1
    )
    assert "unfinished" in export_command(stopped, "json", None)

    keep_journal_until(stopped, lambda e: e["event"] == "demo_saved")
    assert summarise_session(stopped)["rounds"] == []
    assert "No round has been evaluated yet." in export_session(stopped, "md").read_text()
    page = Tags()
    page.feed(export_session(stopped, "html").read_text())
    assert page.open == [] and "svg" not in page.seen


def test_an_unreadable_episode_file_is_a_warning_not_a_failure(session, tmp_path):
    damaged = copy_session(session, tmp_path / "damaged")
    (damaged / "episodes" / "r01_e00001.npz").write_bytes(b"not a zip file")
    summary = summarise_session(damaged)
    assert (
        summary["rounds"][1]["effort"]["n_cor"]
        == summarise_session(session)["rounds"][1]["effort"]["n_cor"]
    )
    assert any("r01_e00001.npz is unreadable" in w for w in summary["warnings"])
    assert "## Warnings" in export_session(damaged, "md").read_text()


def test_export_imports_neither_torch_nor_pybullet(session, tmp_path):
    code = (
        "import sys\n"
        "from aia_engine.data.export import export_session\n"
        f"for fmt in {FORMATS!r}: export_session({str(session)!r}, fmt, {str(tmp_path)!r})\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'pybullet', 'pybullet_utils')))\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"
    assert len(list(tmp_path.iterdir())) == len(FORMATS) + 1  # and the CSV's per-episode table


# -- the per-episode table, the loss curve, and the training-data exports of a real session --


def test_every_format_has_the_per_episode_table_demonstrations_included(session):
    saved = {(e["round"], e["index"]): e for e in events(session) if e["event"] == "episode_saved"}
    demos = {e["index"]: e for e in events(session) if e["event"] == "demo_saved"}
    rows = summarise_session(session)["episodes"]
    assert [(r["round"], r["episode"], r["kind"]) for r in rows] == [
        (0, 0, "demonstration"), (0, 1, "demonstration"), (1, 0, "teaching"), (1, 1, "teaching")
    ]
    for row in rows[:2]:
        assert row["length"] == demos[row["episode"]]["length"] and row["success"] is True
        assert row["control"] == "demonstration" and row["takeovers"] == row["teacher_steps"] == 0
    for row in rows[2:]:
        event = saved[(row["round"], row["episode"])]
        labels = load_episode(session / event["file"], frames=False)
        idle = int(np.sum(labels.feedback == Feedback.IDLE))
        assert (row["takeovers"], row["correction_steps"], row["marked_good"], row["marked_bad"]) == (
            event["interventions"], event["n_cor"], event["n_pos"], event["n_neg"])
        assert row["idle_steps"] == idle and row["success"] == event["success"]
        assert row["agent_steps"] == int(np.sum(labels.source == 1))
        assert row["teacher_steps"] == int(np.sum(labels.source == 2))
        assert row["agent_steps"] + row["teacher_steps"] == row["length"] == event["length"]

    markdown = export_session(session, "md").read_text()
    assert "## Episodes" in markdown and "### Demonstrations (round 0)" in markdown
    assert "### Round 1" in markdown
    first = rows[2]
    line = (f"| 0 | {first['control']} | {first['teacher_steps']} | {first['takeovers']} | "
            f"{first['correction_steps']} | {first['marked_good']} | {first['marked_bad']} | "
            f"{first['idle_steps']} | {'yes' if first['success'] else 'no'} | {first['length']} |")
    assert line in markdown

    written = export_session(session, "csv")
    beside = written.with_name("summary.episodes.csv")
    with beside.open(newline="") as f:
        reader = csv.DictReader(f)
        table = list(reader)
    assert reader.fieldnames == list(EPISODE_COLUMNS)
    assert [(t["round"], t["kind"], t["file"]) for t in table] == [
        ("0", "demonstration", "episodes/demo_00000.npz"), ("0", "demonstration", "episodes/demo_00001.npz"),
        ("1", "teaching", "episodes/r01_e00000.npz"), ("1", "teaching", "episodes/r01_e00001.npz")]
    assert [int(t["takeovers"]) for t in table] == [r["takeovers"] for r in rows]
    assert "Round 1" in export_session(session, "html").read_text()


def test_html_draws_each_rounds_training_loss_from_its_checkpoint(session):
    history = summarise_session(session)["loss_history"]
    assert [h["round"] for h in history] == [0, 1]
    assert len(history[1]["train_loss"]) == 1  # --finetune-epochs 1
    trained = {e["round"]: e for e in events(session) if e["event"] == "trained"}
    for h in history:  # the journal keeps the last epoch's loss; the checkpoint every epoch's
        assert h["train_loss"][-1] == trained[h["round"]]["train_loss"]
    page = export_session(session, "html").read_text()
    chart = re.search(r'<svg[^>]*aria-label="Training loss per epoch.*?</svg>', page, re.DOTALL).group()
    ElementTree.fromstring(chart)
    assert chart.count("<polyline") + chart.count("<circle") == 2  # one line per round
    assert f"round 1: 1 epochs, last loss {history[1]['train_loss'][-1]:.4f}" in chart


def test_a_session_copied_without_checkpoints_exports_without_the_loss_curve(session, tmp_path):
    copied = copy_session(session, tmp_path / "no-weights")
    summary = summarise_session(copied)
    assert summary["loss_history"] == [] and summary["warnings"] == []
    assert "No readable checkpoint records a training loss yet." in export_session(copied, "html").read_text()


def test_loss_history_reads_the_header_alone_and_skips_what_it_cannot_read(tmp_path):
    from aia_engine.data.loss_history import loss_history
    from aia_engine.data.session import Session, SessionSpec

    session = Session(tmp_path, SessionSpec(task="push_button", method="aia"), {})
    (tmp_path / "checkpoints").mkdir()
    report = {"report": {"train_loss": [1.0, float("nan"), 0.25], "val_loss": []}}
    header = json.dumps({"__metadata__": {"aia_checkpoint": json.dumps({"info": report})}}).encode()
    session.checkpoint_path(0).write_bytes(len(header).to_bytes(8, "little") + header + b"\0" * 16)
    session.checkpoint_path(1).write_bytes(b"\xff" * 8)  # an absurd header length
    session.checkpoint_path(2).write_bytes(b"short")
    assert loss_history(session, [0, 1, 2, 3]) == [
        {"round": 0, "train_loss": [1.0, None, 0.25], "val_loss": []}
    ]


def test_loss_chart_axes():
    from aia_engine.render.charts import runs, svg_loss
    from aia_engine.render.svg import linear_ticks, log_ticks

    assert linear_ticks(1.85) == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert linear_ticks(0.03) == [0.0, 0.01, 0.02, 0.03, 0.04]
    assert log_ticks([0.04, 1.3]) == [0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0]
    assert log_ticks([0.1, 1.0]) == [0.1, 0.2, 0.5, 1.0]
    assert log_ticks([3e-4, 0.2]) == [0.0002, 0.001, 0.01, 0.1, 0.2]  # wide: powers of ten
    assert runs([1.0, None, 0.5, 0.4]) == [[(0, 1.0)], [(2, 0.5), (3, 0.4)]]
    svg = svg_loss([{"round": 0, "train_loss": [1.0, 0.05]}, {"round": 1, "train_loss": [0.04]}])
    ElementTree.fromstring(svg)
    assert "log loss axis" in svg and svg.count("<polyline") == 1 and svg.count("<circle") == 1


def test_the_real_session_exports_as_training_data_through_the_command(session, tmp_path, capsys):
    h5py = pytest.importorskip("h5py", reason="the robomimic export's test needs h5py (.[test])")
    pq = pytest.importorskip("pyarrow.parquet", reason="the LeRobot export's test needs pyarrow (.[test])")
    from aia_engine.cli import main

    files = [e["file"] for e in events(session) if e["event"] in ("demo_saved", "episode_saved")]
    assert main(["export", str(session), "--format", "robomimic", str(tmp_path / "s.hdf5")]) == 0
    assert main(["export", str(session), "--format", "lerobot", str(tmp_path / "lerobot")]) == 0
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 's.hdf5'} (robomimic: {len(files)} demos" in out
    assert f"wrote {tmp_path / 'lerobot'} (LeRobot dataset v3.0: {len(files)} episodes" in out
    last = load_episode(session / files[-1])
    with h5py.File(tmp_path / "s.hdf5", "r") as f:
        demo = f[f"data/demo_{len(files) - 1}"]
        assert np.array_equal(demo["obs/robot0_eye_in_hand_image"][()], last.frames)
        assert np.array_equal(demo["actions"][()], last.actions)
        assert "agentview_image" not in demo["obs"]  # `aia run` records no scene camera
    data = pq.read_table(tmp_path / "lerobot" / "data" / "chunk-000" / "file-000.parquet")
    actions = np.array(data.column("action").to_pylist(), np.float32)
    assert np.array_equal(actions[-last.length:], last.actions)
    assert data.num_rows == sum(load_episode(session / f, frames=False).length for f in files)
