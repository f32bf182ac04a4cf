"""What the training-data exports (LeRobot, robomimic) share: the session's episodes in order,
the optional writer libraries, and the rules for the output path.

Episodes: every journaled demonstration (round 0), then each teaching round's episodes, in
order; evaluation rollouts are not kept and so not exported. A file that cannot be read, or
that does not match its journal event, stops the export naming it: training data is never
exported with a hole in it.

Output: an existing file, or an existing directory that is not empty, is refused unless the
caller forces it, and a forced directory must be an earlier dataset export (it is replaced as a
whole, never merged into). Everything is written under a temporary name beside the target
(``NAME.tmp-PID``) and renamed into place once complete, so a failed or interrupted export
leaves the old output, or none, never a half-written one.
"""

from __future__ import annotations

import contextlib
import glob
import importlib
import os
import shutil
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aia_engine.data.atomic import TMP_MARK, DiskFullError, fsync_dir, is_disk_full, process_alive
from aia_engine.data.episode import Episode, EpisodeFileError, load_episode
from aia_engine.data.export import ExportError
from aia_engine.data.journal import read_journal
from aia_engine.data.safe_paths import make_directories_inside, open_regular_file
from aia_engine.data.session import JOURNAL, Session, SessionState, demo_file, episode_file

DATASET_FORMATS = ("lerobot", "robomimic")
# What each format's writer imports, and the optional extra that installs it.
WRITER_LIBRARY = {"lerobot": "pyarrow", "robomimic": "h5py"}


@dataclass(frozen=True)
class SessionEpisode:
    """One exported episode: where it sits in the session and what the journal says of it."""

    kind: str  # "demonstration" | "teaching"
    round: int  # 0 for the demonstrations
    index: int
    file: str  # relative to the session
    event: dict

    @property
    def success(self) -> bool:
        # A demonstration is recorded until the oracle succeeds (aia_engine.teach.loop).
        return True if self.kind == "demonstration" else bool(self.event["success"])

    @property
    def interventions(self) -> int:
        return 0 if self.kind == "demonstration" else int(self.event["interventions"])


def require_writer(fmt: str):
    """The writer library of ``fmt``, or an error that says how to install it."""
    name = WRITER_LIBRARY[fmt]
    try:
        return importlib.import_module(name)
    except ImportError:
        raise ExportError(
            f"the {fmt} export needs {name}, which is not installed; install it with "
            f"pip install -e '.[{fmt}]' in the studio's checkout "
            f"(or pip install 'aia-studio[{fmt}]')"
        ) from None


def session_episodes(session: Session) -> list[SessionEpisode]:
    """The session's journaled demonstrations and teaching episodes, in training order."""
    state = SessionState.replay(read_journal(session.path / JOURNAL).events)
    episodes = [
        SessionEpisode("demonstration", 0, i, demo_file(i), e) for i, e in sorted(state.demos.items())
    ]
    episodes += [
        SessionEpisode("teaching", r, k, episode_file(r, k), e)
        for (r, k), e in sorted(state.episodes.items())
    ]
    if not episodes:
        raise ExportError(
            f"{session.path} has no demonstrations or teaching episodes yet; nothing to export"
        )
    return episodes


def load_session_episode(session: Session, item: SessionEpisode) -> Episode:
    """The episode with its frames; damage or a mismatch with the journal is an ExportError."""
    path = session.path / item.file
    try:
        episode = load_episode(path)
    except EpisodeFileError as exc:
        raise ExportError(f"{exc}; check the session with `aia doctor {session.path}`") from None
    if episode.length != item.event.get("length"):
        raise ExportError(
            f"{path}: holds {episode.length} steps, its journal event says "
            f"{item.event.get('length')}; check the session with `aia doctor {session.path}`"
        )
    return episode


def scene_shape(session: Session, episodes: list[SessionEpisode]) -> tuple[int, int, int] | None:
    """The scene camera's frame shape (H, W, 3) if any episode recorded it, else None.

    Read from the arrays' headers only. Demonstrations are recorded without the scene camera,
    so a session taught in the app has it in its teaching episodes only; the exports fill the
    others with black frames and say which episodes have it."""
    shapes = {}
    for item in episodes:
        shape = _array_shape(session.path / item.file, "scene_frames")
        if shape is not None:
            shapes[item.file] = shape[1:]
    found = set(shapes.values())
    if len(found) > 1:
        raise ExportError(
            f"{session.path}: scene frames of different sizes ({', '.join(map(str, sorted(found)))}); "
            "the exports need one size per camera"
        )
    return found.pop() if found else None


def _array_shape(path: Path, name: str) -> tuple[int, ...] | None:
    """The shape of array ``name`` in an episode file, from its .npy header (None: not there)."""
    try:
        with open_regular_file(path) as f, zipfile.ZipFile(f) as archive, archive.open(f"{name}.npy") as member:
            version = np.lib.format.read_magic(member)
            read = (
                np.lib.format.read_array_header_1_0
                if version == (1, 0)
                else np.lib.format.read_array_header_2_0
            )
            shape, _, _ = read(member)
    except KeyError:
        return None
    except Exception as exc:  # whatever a damaged file makes the zip or npy readers raise
        raise ExportError(
            f"{path}: damaged or not an episode file ({type(exc).__name__}); "
            f"check the session with `aia doctor {path.parent.parent}`"
        ) from None
    return tuple(int(n) for n in shape)


def scene_or_black(episode: Episode, shape: tuple[int, int, int]) -> np.ndarray:
    if episode.scene_frames is not None:
        return episode.scene_frames
    return np.zeros((episode.length, *shape), np.uint8)


def rewards_and_dones(episode: Episode) -> tuple[np.ndarray, np.ndarray]:
    """Sparse task reward (1 on the last step of a successful episode) and the episode's end."""
    rewards = np.zeros(episode.length, np.float32)
    dones = np.zeros(episode.length, bool)
    if episode.length:
        rewards[-1] = float(episode.success)
        dones[-1] = True
    return rewards, dones


# -- output paths --------------------------------------------------------------------------


def output_file(session: Session, out: Path | None, default_name: str, force: bool) -> Path:
    """The file to write: ``out`` (an existing directory gets <session>.<suffix> inside)."""
    if out is None:
        target = session.path / "export" / default_name
        make_directories_inside(session.path, target.parent)  # never through a link
    else:
        target = Path(out)
        if target.is_dir():
            target = target / f"{session.path.resolve().name}{Path(default_name).suffix}"
    target = _resolved(target)
    if not target.parent.is_dir():
        raise ExportError(f"cannot write {target}: directory {target.parent} does not exist")
    if target.is_dir():
        raise ExportError(f"cannot write {target}: it is a directory")
    if target.exists() and not force:
        raise ExportError(f"{target} exists; choose another path, or add --force to replace it")
    return target


def output_dir(
    session: Session, out: Path | None, default_name: str, force: bool, marker: str
) -> Path:
    """The directory to write; ``marker`` is the file that shows an earlier export."""
    if out is None:
        target = session.path / "export" / default_name
        make_directories_inside(session.path, target.parent)  # never through a link
    else:
        target = Path(out)
    target = _resolved(target)
    if not target.parent.is_dir():
        raise ExportError(f"cannot write {target}: directory {target.parent} does not exist")
    if target.exists() and not target.is_dir():
        raise ExportError(f"cannot write {target}: it exists and is not a directory")
    if target.is_dir() and any(target.iterdir()):
        if not force:
            raise ExportError(
                f"{target} exists and is not empty; choose another directory, or add --force "
                "to replace an earlier export there"
            )
        if not (target / marker).is_file():
            raise ExportError(
                f"{target} is not empty and holds no earlier export ({marker} is missing); "
                "--force replaces only an earlier export: choose another directory"
            )
    return target


def _resolved(path: Path) -> Path:
    """The path with its symbolic links followed, so the temporary sits beside the real target."""
    return path.expanduser().resolve()


@contextlib.contextmanager
def atomic_file(target: Path) -> Iterator[Path]:
    """A temporary path to write; renamed over ``target`` when the block succeeds."""
    _remove_dead(target)
    tmp = target.with_name(f"{target.name}{TMP_MARK}{os.getpid()}")
    with _cleaned(tmp, lambda: tmp.unlink(missing_ok=True), target):
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, target)
    fsync_dir(target.parent)


@contextlib.contextmanager
def atomic_dir(target: Path) -> Iterator[Path]:
    """A temporary directory to fill; it takes ``target``'s place when the block succeeds."""
    _remove_dead(target)
    tmp = target.with_name(f"{target.name}{TMP_MARK}{os.getpid()}")
    tmp.mkdir()
    with _cleaned(tmp, lambda: shutil.rmtree(tmp, ignore_errors=True), target):
        yield tmp
        if target.is_dir() and any(target.iterdir()):
            old = target.with_name(f"{target.name}.old{TMP_MARK}{os.getpid()}")
            os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)  # over an empty directory, or where there is none
    fsync_dir(target.parent)


@contextlib.contextmanager
def _cleaned(tmp: Path, remove: Callable[[], None], target: Path) -> Iterator[None]:
    try:
        yield
    except BaseException as exc:
        remove()
        if isinstance(exc, OSError) and is_disk_full(exc):
            raise DiskFullError(target) from None
        if isinstance(exc, OSError):
            raise ExportError(f"cannot write {target} ({exc.strerror or exc})") from None
        raise


def _remove_dead(target: Path) -> None:
    """What crashed exports of ``target`` left behind: temporaries whose process is gone."""
    for tmp in target.parent.glob(f"{glob.escape(target.name)}*{TMP_MARK}*"):
        _, mark, pid = tmp.name.rpartition(TMP_MARK)
        if mark and pid.isdigit() and int(pid) != os.getpid() and not process_alive(int(pid)):
            shutil.rmtree(tmp, ignore_errors=True) if tmp.is_dir() else tmp.unlink(missing_ok=True)


# -- the command ---------------------------------------------------------------------------


def dataset_export_command(
    session: str | Path, fmt: str, out: str | Path | None = None, force: bool = False
) -> str:
    """`aia export --format lerobot|robomimic`: write the dataset; returns what to print."""
    if fmt == "lerobot":
        from aia_engine.data.export_lerobot import export_lerobot as export  # a cycle: it imports this module
    elif fmt == "robomimic":
        from aia_engine.data.export_robomimic import export_robomimic as export  # a cycle, as lerobot's
    else:
        raise ExportError(f"unknown dataset format {fmt!r}; valid: {', '.join(DATASET_FORMATS)}")
    return export(Path(session), Path(out) if out else None, force)
