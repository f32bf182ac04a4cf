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
    [(["--n", "0"], "must be a whole number from 1 to 1000, got '0'"), (["--n", "two"], "not a whole number"),
     (["--n", "1001"], "must be a whole number from 1 to 1000"),
     (["--n", "1", "--seed", "-3"], "-3 is not a whole number from 0 to 2147483647")],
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
    assert "is a file, not a directory" in capsys.readouterr().err
    assert target.read_text() == "keep me"


def test_train_then_eval_from_the_command_line(tmp_path, capsys):
    demos = tmp_path / "demos"
    assert main(["demos", "--task", "push_button", "--n", "3", "--out", str(demos), "--no-scene"]) == 0
    ck = tmp_path / "[bold red]bc\x1b[2J.safetensors"  # a hostile name is printed as it is
    assert main(["train", str(demos), "--out", str(ck), "--epochs", "1"]) == 0
    assert ck.exists()
    assert "[bold red]bc\\x1b[2J.safetensors" in capsys.readouterr().out
    assert main(["eval", str(ck), "--episodes", "1", "--json", str(tmp_path / "e.json")]) == 0
    out = capsys.readouterr().out
    assert "success" in out and "[bol" in out and "\x1b" not in out  # the title wraps the long path
    # The checkpoint knows its task: evaluating it on another is refused.
    assert main(["eval", str(ck), "--task", "pick_and_lift", "--episodes", "1"]) == 1
    assert "was trained on push_button" in capsys.readouterr().err


def test_eval_refuses_a_file_that_is_not_a_checkpoint(tmp_path, capsys):
    junk = tmp_path / "model.safetensors"
    junk.write_bytes(b"\x80\x04not a checkpoint")
    assert main(["eval", str(junk), "--task", "push_button"]) == 1
    assert "not an aia checkpoint" in capsys.readouterr().err


def test_train_on_a_directory_without_episodes(tmp_path, capsys):
    assert main(["train", str(tmp_path), "--out", str(tmp_path / "x.safetensors")]) == 1
    assert "holds no episode files" in capsys.readouterr().err
    assert not (tmp_path / "x.safetensors").exists()


def test_the_command_line_parses_without_importing_torch_or_pybullet():
    """`aia --help` and every parse must stay instant: the heavy engine loads only to run."""
    code = "from aia_engine.cli import build_parser; build_parser().parse_args(['bench', 'sweep', 'quick'])"
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", code],
                         capture_output=True, text=True, check=True).stderr
    loaded = {line.rsplit("|", 1)[-1].strip().split(".")[0] for line in out.splitlines()}
    assert not loaded & {"torch", "pybullet"}
