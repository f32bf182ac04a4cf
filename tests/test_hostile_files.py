"""Hostile files cost what a sound one costs: an episode file that declares 40,000 steps of
frames, zip bombs and crafted checkpoint headers are refused with the project's own error naming
the file, before anything is inflated or allocated, by `aia train`, `aia eval` and `aia doctor`
run as subprocesses under an address-space limit, so a regression fails the test instead of
exhausting the machine."""

from __future__ import annotations

import json
import re
import os
import resource
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

from aia_engine import limits
from aia_engine.data.episode import EpisodeFileError, load_episode, save_episode
from aia_engine.policy.checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint
from aia_engine.policy.network import ConvLSTMPolicy, PolicyConfig
from aia_engine.policy.normalise import Normaliser
from conftest import build_session, make_episode

# A normal `aia eval`, `aia train` or `aia doctor` on a session with checkpoints peaks at 0.9-1.1
# GiB of address space (most of it torch's libraries); the 40,000-step file alone would take
# 1.8 GiB to inflate, training on it 24 GB.
MEMORY_LIMIT = 2 << 30
FRAME_BYTES = 128 * 128 * 3
LONG = 40_000  # steps the crafted episode declares


def limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def aia_side_by_side(*commands: tuple[str, ...]) -> list[subprocess.CompletedProcess]:
    """Run command lines at once, each in a child process that cannot take more than
    MEMORY_LIMIT (side by side, as most of each one's time is importing torch)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    children = [subprocess.Popen([sys.executable, "-m", "aia_engine.cli", *args], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, preexec_fn=limit_memory, env=env)
                for args in commands]
    try:
        outputs = [child.communicate(timeout=300) for child in children]
        return [subprocess.CompletedProcess(args, child.returncode, *output)
                for args, child, output in zip(commands, children, outputs)]
    finally:
        for child in children:
            child.kill()
            child.wait()


def assert_refused(result: subprocess.CompletedProcess, path: Path, problem: str) -> None:
    text = " ".join((result.stdout + result.stderr).split())
    assert "Traceback" not in text, text
    assert result.returncode == 1, text
    assert f"{path.name}: " in text and problem in text, text


# -- crafting zip archives -----------------------------------------------------------------


def npy_header(shape: tuple, descr: str) -> bytes:
    header = repr({"descr": descr, "fortran_order": False, "shape": shape}).encode()
    header += b" " * (63 - (10 + len(header)) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header


def zeros_member(prefix: bytes, zeros: int) -> tuple[bytes, int, int]:
    """``prefix`` and ``zeros`` zero bytes as a raw deflate stream, its CRC and its size, made in
    a fraction of a second: after a full flush, 16 MiB of zeros always compress to the same bytes."""
    block = bytes(1 << 24)
    whole, rest = divmod(zeros, len(block))
    deflate = zlib.compressobj(9, zlib.DEFLATED, -15)
    parts = [deflate.compress(prefix) + deflate.flush(zlib.Z_FULL_FLUSH)]
    parts += [deflate.compress(block) + deflate.flush(zlib.Z_FULL_FLUSH)] * whole
    parts.append(deflate.compress(bytes(rest)) + deflate.flush())
    crc = zlib.crc32(prefix)
    for _ in range(whole):
        crc = zlib.crc32(block, crc)
    return b"".join(parts), zlib.crc32(bytes(rest), crc), len(prefix) + zeros


def deflated(data: bytes) -> tuple[bytes, int, int]:
    deflate = zlib.compressobj(6, zlib.DEFLATED, -15)
    return deflate.compress(data) + deflate.flush(), zlib.crc32(data), len(data)


def write_zip(path: Path, members: dict[str, tuple[bytes, int, int]], declared: dict[str, int] = {}) -> Path:
    """A deflated zip archive; ``declared`` overrides a member's uncompressed size in its headers."""
    body, directory = bytearray(), bytearray()
    for name, (data, crc, size) in members.items():
        size = declared.get(name, size)
        encoded = name.encode()
        directory += struct.pack("<4s6H3L5H2L", b"PK\x01\x02", 20, 20, 0, 8, 0, 0x21, crc, len(data), size,
                                 len(encoded), 0, 0, 0, 0, 0, len(body)) + encoded
        body += struct.pack("<4s5H3L2H", b"PK\x03\x04", 20, 0, 8, 0, 0x21, crc, len(data), size,
                            len(encoded), 0) + encoded + data
    end = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, len(members), len(members), len(directory), len(body), 0)
    path.write_bytes(bytes(body + directory + end))
    return path


def sound_members(length: int = 4) -> dict[str, bytes]:
    """The .npy members of a sound episode file of ``length`` steps."""
    episode = make_episode(length=length, scene=False)
    members = {f"{name}.npy": npy_header(value.shape, value.dtype.str) + value.tobytes()
               for name in ("frames", "proprio", "actions", "source", "feedback", "stages")
               for value in [getattr(episode, name)]}
    text = json.dumps(episode.header()).encode()
    members["header.npy"] = npy_header((len(text),), "|u1") + text
    return members


def long_episode(path: Path, steps: int = LONG) -> Path:
    """The issue's file: 1.9 MB that declares ``steps`` steps of frames (zeros), every size and
    CRC true, its header saying so too."""
    members = {name: deflated(data) for name, data in sound_members().items()}
    header = {**make_episode(length=4, scene=False).header(), "length": steps}
    text = json.dumps(header).encode()
    members["header.npy"] = deflated(npy_header((len(text),), "|u1") + text)
    members["frames.npy"] = zeros_member(npy_header((steps, 128, 128, 3), "|u1"), steps * FRAME_BYTES)
    for name, shape, descr, itemsize in (("proprio", (steps, 8), "<f4", 4), ("actions", (steps, 8), "<f4", 4),
                                         ("source", (steps,), "|u1", 1), ("feedback", (steps,), "|u1", 1),
                                         ("stages", (steps, 3), "|b1", 1)):
        members[f"{name}.npy"] = zeros_member(npy_header(shape, descr), int(np.prod(shape)) * itemsize)
    return write_zip(path, members)


def lying_npy_header(path: Path) -> Path:
    """The zip declares a 4-step frames array; its .npy header declares 40,000 steps."""
    members = {name: deflated(data) for name, data in sound_members().items()}
    data = sound_members()["frames.npy"]
    prefix = npy_header((LONG, 128, 128, 3), "|u1")
    members["frames.npy"] = deflated(prefix + data[len(npy_header((4, 128, 128, 3), "|u1")):])
    return write_zip(path, members)


def inflates_past_its_size(path: Path) -> Path:
    """A zip bomb: frames that declare 4 steps (and their true size) but inflate to 1.9 GB."""
    members = {name: deflated(data) for name, data in sound_members().items()}
    data, crc, _ = zeros_member(npy_header((4, 128, 128, 3), "|u1"), LONG * FRAME_BYTES)
    members["frames.npy"] = (data, crc, len(sound_members()["frames.npy"]))
    return write_zip(path, members)


def declares_a_huge_member(path: Path) -> Path:
    """A zip bomb: a stray 1.9 GB member beside sound ones, and a header declaring 2 GB."""
    members = {name: deflated(data) for name, data in sound_members().items()}
    members["bomb.npy"] = zeros_member(b"", LONG * FRAME_BYTES)
    return write_zip(path, members, declared={"header.npy": 2_000_000_000})


def many_members(path: Path, count: int = 60_000) -> Path:
    """A zip whose directory lists ``count`` members (the zip reader builds a record for each)."""
    members = {name: deflated(data) for name, data in sound_members().items()}
    members.update({f"m{i}": (b"\x03\x00", 0, 0) for i in range(count)})
    return write_zip(path, members)


def huge_scene(path: Path) -> Path:
    """Scene frames of 4 steps, each 100,000 x 100,000 pixels (120 TB)."""
    members = {name: deflated(data) for name, data in sound_members().items()}
    members["scene_frames.npy"] = deflated(npy_header((4, 100_000, 100_000, 3), "|u1"))
    return write_zip(path, members)


def many_stages(path: Path) -> Path:
    members = {name: deflated(data) for name, data in sound_members().items()}
    members["stages.npy"] = zeros_member(npy_header((4, 10_000_000), "|b1"), 40_000_000)
    return write_zip(path, members)


HOSTILE_EPISODES = {
    "40,000 steps of frames": (long_episode, "frames has shape (40000, 128, 128, 3), expected (at most 300, 128, 128, 3)"),
    "a .npy header declaring 40,000 steps": (lying_npy_header, "frames has shape (40000, 128, 128, 3)"),
    "a member inflating past its size": (inflates_past_its_size, "damaged or not an episode file"),
    "a 2 GB header, a 1.9 GB stray member": (declares_a_huge_member, "damaged or not an episode file (header declares 2000000000 bytes, its shape (160,) needs 288)"),
    "60,000 members": (many_members, "damaged or not an episode file (its zip directory declares 60007 members"),
    "120 TB of scene frames": (huge_scene, "scene_frames has shape (4, 100000, 100000, 3)"),
    "10 million stages": (many_stages, "stages has shape (4, 10000000), expected (at most 300, at most 16)"),
}


def test_the_crafted_zips_are_what_they_say(tmp_path):
    """The crafting itself: a sound episode written by the helper loads; the 40,000-step file is
    1.9 MB and its zip declares 40,000 steps of frames, every CRC true."""
    import zipfile

    sound = write_zip(tmp_path / "episode_00000.npz", {n: deflated(d) for n, d in sound_members().items()})
    assert load_episode(sound).length == 4
    long = long_episode(tmp_path / "episode_00001.npz")
    assert 1_000_000 < long.stat().st_size < 3_000_000
    with zipfile.ZipFile(long) as archive:
        assert archive.getinfo("frames.npy").file_size == 128 + LONG * FRAME_BYTES
        assert archive.testzip() is None  # every member inflates to its size and CRC


@pytest.mark.parametrize("craft", HOSTILE_EPISODES)
def test_a_hostile_episode_is_refused_before_it_is_inflated(tmp_path, craft):
    make, problem = HOSTILE_EPISODES[craft]
    path = make(tmp_path / "episode_00000.npz")
    with pytest.raises(EpisodeFileError, match=re.escape(f"{path}: {problem}")):
        load_episode(path)
    if craft != "a member inflating past its size":  # listings skip the frames, and their CRCs
        with pytest.raises(EpisodeFileError, match=re.escape(f"{path}: {problem}")):
            load_episode(path, frames=False)


def test_an_episode_of_the_longest_steps_loads_and_one_more_is_refused(tmp_path):
    save_episode(make_episode(length=limits.MAX_EPISODE_STEPS, scene=False), tmp_path / "episode_00000.npz")
    assert load_episode(tmp_path / "episode_00000.npz").length == limits.MAX_EPISODE_STEPS
    save_episode(make_episode(length=limits.MAX_EPISODE_STEPS + 1, scene=False), tmp_path / "episode_00001.npz")
    with pytest.raises(EpisodeFileError, match=rf"frames has shape \(301, 128, 128, 3\), expected "
                       rf"\(at most 300, 128, 128, 3\): no task runs more than 300 steps"):
        load_episode(tmp_path / "episode_00001.npz")


@pytest.mark.parametrize("craft", ["40,000 steps of frames", "a .npy header declaring 40,000 steps",
                                   "a member inflating past its size", "60,000 members"])
def test_aia_train_and_doctor_refuse_a_hostile_episode_within_the_memory_limit(tmp_path, craft):
    make, problem = HOSTILE_EPISODES[craft]
    episodes = tmp_path / "episodes"
    episodes.mkdir()
    in_directory = make(episodes / "episode_00000.npz")
    session = build_session(tmp_path / "session")
    in_session = make(session / "episodes" / "r01_e00000.npz")
    train, doctor = aia_side_by_side(
        ("train", str(episodes), "--out", str(tmp_path / "out.safetensors"), "--epochs", "1"),
        ("doctor", str(session)),
    )
    assert_refused(train, in_directory, problem)
    assert not (tmp_path / "out.safetensors").exists()
    assert_refused(doctor, in_session, problem)


# -- crafted checkpoints -------------------------------------------------------------------


def sound_checkpoint(path: Path) -> Path:
    norm = Normaliser(np.zeros(8, np.float32), np.ones(8, np.float32))
    policy = ConvLSTMPolicy(PolicyConfig(channels=(4, 8, 8), embedding=32, hidden=32))
    save_checkpoint(Checkpoint(policy, norm, norm, {"task": "push_button", "training_seeds": [1, 2]}), path)
    return path


def with_header(path: Path, header) -> Path:
    """``path``'s tensors under another safetensors header (JSON text, or a value to dump)."""
    raw = path.read_bytes()
    tensors = raw[8 + int.from_bytes(raw[:8], "little"):]
    text = (header if isinstance(header, str) else json.dumps(header)).encode()
    path.write_bytes(len(text).to_bytes(8, "little") + text + tensors)
    return path


def with_metadata(path: Path, edit) -> Path:
    """``path`` with its aia metadata (JSON text) replaced by ``edit(metadata as a dict)``."""
    raw = path.read_bytes()
    header = json.loads(raw[8 : 8 + int.from_bytes(raw[:8], "little")])
    header["__metadata__"]["aia_checkpoint"] = edit(json.loads(header["__metadata__"]["aia_checkpoint"]))
    return with_header(path, header)


def with_length(path: Path, length: int, pad: int = 0) -> Path:
    """``path`` with its header's declared length replaced (and ``pad`` bytes added at the end)."""
    path.write_bytes(length.to_bytes(8, "little") + path.read_bytes()[8:] + bytes(pad))
    return path


DEEP = 200_000


def header_of(path: Path) -> dict:
    raw = path.read_bytes()
    return json.loads(raw[8 : 8 + int.from_bytes(raw[:8], "little")])


def with_fields(**fields):
    """A craft: the aia metadata with ``fields`` replaced."""
    return lambda path: with_metadata(path, lambda meta: json.dumps({**meta, **fields}))


def with_config(**sizes):
    return lambda path: with_metadata(
        path, lambda meta: json.dumps({**meta, "config": {**meta["config"], **sizes}})
    )


NESTED = "[" * DEEP + "]" * DEEP
WIDE = {"channels": [4096] * 3, "embedding": 4096, "hidden": 4096}
HOSTILE_CHECKPOINTS = {
    "a header that is a JSON list": (lambda p: with_header(p, "[1]"), "its header is not a JSON object"),
    "__metadata__ 5": (lambda p: with_header(p, {**header_of(p), "__metadata__": 5}),
                       "its __metadata__ is not a JSON object"),
    "aia metadata [1]": (lambda p: with_metadata(p, lambda m: "[1]"),
                         "its aia_checkpoint metadata is not a JSON object"),
    "aia metadata 1e999": (lambda p: with_metadata(p, lambda m: "1e999"), "1e999 is not a finite number"),
    "aia metadata not text": (lambda p: with_header(p, {**header_of(p), "__metadata__": {"aia_checkpoint": 5}}),
                              "its aia_checkpoint metadata is not text"),
    "aia metadata nested 200,000 deep": (lambda p: with_metadata(p, lambda m: NESTED),
                                         "its aia_checkpoint metadata nests more than"),
    "header nested 200,000 deep": (lambda p: with_header(p, NESTED), "its header nests more than"),
    "info nested 100 deep": (with_fields(info=json.loads("[" * 100 + "]" * 100)),
                             "its aia_checkpoint metadata nests 33 levels deep"),
    "config 5": (with_fields(config=5), "its config is not a JSON object"),
    "a config of 4096-wide layers": (with_config(**WIDE), "its weights do not fit its config"),
    "a width of 10**18": (with_config(hidden=10**18),
                          "its config's hidden is 1000000000000000000, not a whole number from 1 to 4096"),
    "a 5,000-digit number": (lambda p: with_metadata(p, lambda m: json.dumps(m)[:-1] + ', "x": ' + "9" * 5000 + "}"),
                             "Exceeds the limit (4300 digits) for integer string conversion"),
    "NaN statistics": (with_fields(proprio_norm={"mean": [0] * 8, "std": [float("nan")] * 8}),
                       "NaN is not a number JSON allows"),
    "statistics of 3 dimensions": (with_fields(action_norm={"mean": [0] * 3, "std": [1] * 3}),
                                   "its action_norm does not have 8 dimensions"),
    "info 5": (with_fields(info=5), "its info is not a JSON object"),
    "training seeds 5": (with_fields(info={"training_seeds": 5}), "its info's training_seeds are not a list of seeds"),
    "task [1]": (with_fields(info={"task": [1]}), "its info's task is not a name"),
    "format [[...]]": (with_fields(format=[[0] * 10000]),
                       "checkpoint format [[0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, is not supported"),
    "a header declaring 1 EB": (lambda p: with_length(p, 10**18), "no safetensors header"),
    "a header declaring 17 MiB": (lambda p: with_length(p, 17 << 20, pad=17 << 20),
                                  "its header declares 17825792 bytes, more than the 16777216 of any checkpoint"),
}


@pytest.mark.parametrize("craft", HOSTILE_CHECKPOINTS)
def test_a_crafted_checkpoint_is_refused_naming_the_file(tmp_path, craft):
    make, problem = HOSTILE_CHECKPOINTS[craft]
    path = make(sound_checkpoint(tmp_path / "model.safetensors"))
    with pytest.raises(CheckpointError) as refused:
        load_checkpoint(path)
    assert str(refused.value).startswith(f"{path}: ") and problem in str(refused.value)


def test_a_sound_checkpoint_still_loads(tmp_path):
    checkpoint = load_checkpoint(sound_checkpoint(tmp_path / "model.safetensors"))
    assert checkpoint.training_seeds == {1, 2} and checkpoint.info["task"] == "push_button"


def test_a_checkpoint_larger_than_any_is_refused_unread(tmp_path):
    path = tmp_path / "model.safetensors"
    with open(path, "wb") as f:
        f.truncate(limits.MAX_CHECKPOINT_BYTES + 1)  # sparse: no disk used
    with pytest.raises(CheckpointError, match=f"{path}: not an aia checkpoint \\(larger than any: at most 256 MiB\\)"):
        load_checkpoint(path)


@pytest.mark.parametrize("craft", ["a header that is a JSON list", "__metadata__ 5", "aia metadata [1]",
                                   "aia metadata 1e999", "aia metadata nested 200,000 deep",
                                   "a config of 4096-wide layers"])
def test_aia_eval_train_init_and_doctor_refuse_a_crafted_checkpoint(tmp_path, craft):
    make, problem = HOSTILE_CHECKPOINTS[craft]
    path = make(sound_checkpoint(tmp_path / "model.safetensors"))
    episodes = tmp_path / "episodes"
    episodes.mkdir()
    save_episode(make_episode(length=4, scene=False), episodes / "episode_00000.npz")
    session = build_session(tmp_path / "session")
    in_session = make(session / "checkpoints" / "round_01.safetensors")
    results = aia_side_by_side(
        ("eval", str(path), "--task", "push_button", "--episodes", "1"),
        ("train", str(episodes), "--init", str(path), "--out", str(tmp_path / "out.safetensors"), "--epochs", "1"),
        ("doctor", str(session)),
    )
    for result, file in zip(results, (path, path, in_session)):
        assert_refused(result, file, problem)
    assert not (tmp_path / "out.safetensors").exists()
