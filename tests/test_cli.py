"""The command line: useful output, and bad input met with clear messages and exit codes."""

import subprocess
import sys

import pytest

from aia_engine.cli import main
from aia_engine.data.episode import episode_files, load_episode


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "aia_engine.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_tasks_lists_all_tasks_with_stages():
    out = run("tasks")
    assert out.returncode == 0, out.stderr
    for name in ("pick_and_lift", "push_button", "close_microwave", "take_lid_off_saucepan",
                 "unplug_charger", "put_rubbish_in_bin", "correct trajectory", "grasp rubbish"):
        assert name in out.stdout


def test_unknown_task_lists_valid_names_and_exits_2():
    out = run("demos", "--task", "juggle", "--n", "1", "--out", "x")
    assert out.returncode == 2
    assert "unknown task 'juggle'" in out.stderr
    assert "pick_and_lift" in out.stderr and "put_rubbish_in_bin" in out.stderr


@pytest.mark.parametrize(
    "flags, problem",
    [(["--n", "0"], "must be a whole number >= 1"), (["--n", "two"], "not a whole number"),
     (["--n", "1", "--seed", "-3"], "a seed must be between")],
)
def test_invalid_numbers_exit_2(capsys, flags, problem, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["demos", "--task", "push_button", "--out", str(tmp_path), *flags])
    assert info.value.code == 2
    assert problem in capsys.readouterr().err


def test_demos_records_and_never_overwrites_silently(tmp_path, capsys):
    out = tmp_path / "demos"
    assert main(["demos", "--task", "push_button", "--n", "2", "--seed", "4", "--out", str(out), "--no-scene"]) == 0
    files = episode_files(out)
    assert [f.name for f in files] == ["episode_00000.npz", "episode_00001.npz"]
    eps = [load_episode(f) for f in files]
    assert [e.seed for e in eps] == [4, 5] and all(e.success for e in eps)
    before = [f.read_bytes() for f in files]

    assert main(["demos", "--task", "push_button", "--n", "1", "--out", str(out)]) == 1
    assert "already holds 2 episode(s)" in capsys.readouterr().err
    assert [f.read_bytes() for f in episode_files(out)] == before

    assert main(["demos", "--task", "push_button", "--n", "1", "--seed", "9", "--out", str(out), "--append"]) == 0
    assert [f.name for f in episode_files(out)][-1] == "episode_00002.npz"
    assert [f.read_bytes() for f in episode_files(out)][:2] == before


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("keep me")
    assert main(["demos", "--task", "push_button", "--n", "1", "--out", str(target)]) == 1
    assert "is not a directory" in capsys.readouterr().err
    assert target.read_text() == "keep me"
