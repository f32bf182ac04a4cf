"""`aia doctor`: what is wrong with a session on disk, and what can be repaired.

``examine`` only reads. Each ``Finding`` names the file, what is wrong with it, and what
``repair`` does about it, or, where it cannot, what to do instead. ``repair`` works under the
session lock, never deletes data (files are moved into ``SESSION/quarantine/<time>/``) and
rewrites the journal atomically without the events it drops.

What repair drops keeps the journal consistent with the work built on each event. A session's
work is done in order (demonstrations, pre-training, evaluation, then per round: episodes,
fine-tuning, evaluation) and every demonstration, episode and checkpoint feeds what comes after
it: a policy trained on it, episodes run by that policy. So a damaged or missing demonstration,
episode or checkpoint, an event naming a file the layout does not, or an unreadable journal
line, cuts the journal back to just before it; that work and everything after it goes to
quarantine and `aia resume` redoes it (seeds are fixed by position: the same scenes come back).
An evaluation record feeds nothing: a damaged one drops only its event and the finished mark,
and resume evaluates that round again. A repeated event keeps its first line.

Only regular files are opened: a FIFO, a device or a link in place of a session file is reported
(and a work file moved aside like a damaged one), never read. A link among the directories the
studio writes into cannot be repaired here: it is reported, and repair refuses the session. A
repair either completes or changes nothing: files are moved aside first (undone if a move fails),
then the journal is rewritten (the moves undone if that fails).
"""

from __future__ import annotations

import json
import os
import stat
import time
from dataclasses import dataclass, field
from pathlib import Path

from aia_engine.data.atomic import TMP_MARK, write_bytes_atomic
from aia_engine.data.episode import load_episode
from aia_engine.data.journal import LOCATORS, parse_event, split_lines
from aia_engine.data.lock import LOCK_NAME, SessionLock, describe_holder
from aia_engine.data.safe_paths import (
    NotRegularFileError, kind_of, make_directories_inside, read_regular, remove_empty_directories,
)
from aia_engine.data.session import (
    DESCRIPTION, JOURNAL, MAX_KEPT_EVAL_EPISODES, WORK_DIRS, WRITTEN_UNDER_LOCK, Session, SessionError,
    SpecError, UnfinishedCreationError, kept_eval_file, partial_eval_file, training_state_file, unfinished_creation,
    work_file,
)
from aia_engine.errors import AiaError

QUARANTINE = "quarantine"
MISSING = "missing"


class DoctorError(AiaError):
    pass


@dataclass(frozen=True)
class Fix:
    """What repair changes for one finding (merged over all findings before anything is done).
    An empty one is a stale lock, which repair takes over (and so removes) before all else."""

    cut_torn_tail: bool = False
    rewind_to: int | None = None  # drop journal lines from this one (0-based) on
    drop_lines: tuple[int, ...] = ()
    quarantine: tuple[str, ...] = ()  # files (relative to the session) to move aside


@dataclass(frozen=True)
class Finding:
    file: str  # relative to the session directory
    problem: str  # what is wrong, naming the file
    advice: str  # what --repair does (``fix`` set), or what to do instead (``fix`` None)
    fix: Fix | None = None

    @property
    def repairable(self) -> bool:
        return self.fix is not None


@dataclass
class Examination:
    session: Path
    findings: list[Finding] = field(default_factory=list)
    lines: list[dict | None] = field(default_factory=list)  # journal events; None: unreadable line
    torn_tail: bytes = b""
    files_checked: int = 0

    @property
    def healthy(self) -> bool:
        return not self.findings


def examine(path: Path, check_lock: bool = True) -> Examination:
    """Everything wrong with the session at ``path``; changes nothing."""
    path = Path(path)
    if not path.is_dir():
        raise DoctorError(f"{path} is not a directory")
    remains = unfinished_creation(path)
    if remains:
        raise DoctorError(f"{UnfinishedCreationError(path, remains)}; nothing was saved in it, so there is "
                          "nothing to repair")
    if not os.path.lexists(path / DESCRIPTION) and not os.path.lexists(path / JOURNAL):
        raise DoctorError(f"{path} is not a session directory (no {DESCRIPTION}, no {JOURNAL})")
    exam = Examination(path)
    _check_links(exam)
    _check_description(exam)
    if check_lock:
        _check_lock(exam)
    if _check_journal(exam):  # without a journal, every file would look like an orphan
        _check_orphans(exam)
    return exam


def _add(exam: Examination, file: str, problem: str, advice: str, fix: Fix | None = None) -> None:
    exam.findings.append(Finding(file, problem, advice, fix))


# -- links, session description and lock ------------------------------------------------------


def _check_links(exam: Examination) -> None:
    """A link where the studio writes (or a file where a work folder belongs) is reported; it
    cannot be repaired here, and repair and resume refuse the session while it is there."""
    for name in (DESCRIPTION, LOCK_NAME, *WRITTEN_UNDER_LOCK):
        path = exam.session / name
        try:
            mode = os.lstat(path).st_mode
        except FileNotFoundError:
            continue
        if stat.S_ISLNK(mode):
            _add(exam, name, f"{name} is a symbolic link to {os.readlink(path)}",
                 "the studio never reads or writes through a link in a session, so nothing is repaired or "
                 "resumed while it is there: replace the link with a copy of what it points to, or remove it")
        elif name not in (DESCRIPTION, LOCK_NAME, JOURNAL) and not stat.S_ISDIR(mode):
            _add(exam, name, f"{name} is {kind_of(mode)}, where the session keeps a folder",
                 "move it out of the session; the folder is made anew")


def _check_description(exam: Examination) -> None:
    try:
        Session.open(exam.session)
    except SpecError as exc:
        for problem in exc.problems:
            _add(exam, DESCRIPTION, f"{DESCRIPTION}: invalid spec: {problem}",
                 f"set it to a valid value in {DESCRIPTION}, or restore the file from a backup")
    except SessionError as exc:
        _add(exam, DESCRIPTION, str(exc),
             f"{DESCRIPTION} describes the session (task, method, seeds): restore it from a backup")


def _check_lock(exam: Examination) -> None:
    lock = SessionLock(exam.session)
    try:
        mode = os.lstat(lock.path).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISLNK(mode):
        return  # reported with the links
    if not stat.S_ISREG(mode):
        _add(exam, LOCK_NAME, f"{LOCK_NAME} is {kind_of(mode)}, not a lock file",
             "move it out of the session; the next writer makes the lock file anew")
        return
    holder = lock.holder()
    if holder is None:
        return
    if lock.in_use():
        _add(exam, LOCK_NAME, f"{exam.session} is being written now by {describe_holder(holder)}",
             "nothing is repaired while it runs, and what doctor found may be work in progress; "
             "run doctor again when that process has finished")
    else:
        left_by = (f"left by {describe_holder(holder)}, which is gone" if holder
                   else "left empty by a process that died taking it")
        _add(exam, LOCK_NAME, f"{LOCK_NAME}: a stale lock {left_by}",
             "remove it (the next `aia resume` would take it over as well)", Fix())


# -- the journal and the files its events name ---------------------------------------------------


def _check_journal(exam: Examination) -> bool:
    """Check the journal and the files its events name; whether the journal could be read."""
    try:
        raw = read_regular(exam.session / JOURNAL)
    except FileNotFoundError:
        _add(exam, JOURNAL, f"{JOURNAL} is missing", "without the journal nothing says which work was "
             "done: restore it from a backup")
        return False
    except NotRegularFileError as exc:
        if exc.kind != "a symbolic link":  # links are reported with the links
            _add(exam, JOURNAL, f"{JOURNAL} is {exc.kind}, not a regular file",
                 "without the journal nothing says which work was done: restore it from a backup")
        return False
    except OSError as exc:
        _add(exam, JOURNAL, f"{JOURNAL} cannot be read ({exc.strerror})",
             "check the file's permissions and the disk")
        return False
    lines, exam.torn_tail = split_lines(raw)
    if exam.torn_tail:
        _add(exam, JOURNAL, f"{JOURNAL} ends in a torn line ({len(exam.torn_tail)} bytes of an event that "
             "was never committed: a crash while it was written)", "cut the torn line off",
             Fix(cut_torn_tail=True))
    problems = {}
    for i, line in enumerate(lines):
        try:
            exam.lines.append(parse_event(line))
        except ValueError as exc:
            exam.lines.append(None)
            problems[i] = str(exc)
    first_bad = min(problems, default=None)
    if first_bad is not None:
        _add(exam, JOURNAL, f"{JOURNAL}: line {first_bad + 1} {problems[first_bad]}",
             _rewind_advice(exam, first_bad, f"the work of line {first_bad + 1}"), Fix(rewind_to=first_bad))
    seen: dict[tuple, int] = {}
    end = len(exam.lines) if first_bad is None else first_bad
    for i, event in enumerate(exam.lines[:end]):
        if event["event"] not in LOCATORS:
            continue
        key = (event["event"], *(event[name] for name in LOCATORS[event["event"]]))
        if key in seen:
            _add(exam, JOURNAL, f"{JOURNAL}: line {i + 1} repeats the event of line {seen[key] + 1} "
                 f"({_work_name(event)})", f"drop line {i + 1} (the first one stays)", Fix(drop_lines=(i,)))
            continue
        seen[key] = i
        _check_work_file(exam, i, event)
    return True


def _check_work_file(exam: Examination, i: int, event: dict) -> None:
    expected = work_file(event)
    named = event.get("checkpoint" if event["event"] == "trained" else "file")
    if named is not None and named != expected:
        _add(exam, JOURNAL, f"{JOURNAL}: line {i + 1} names {named!r}, but the session keeps "
             f"{_work_name(event)} in {expected!r}", _rewind_advice(exam, i, _work_name(event)), Fix(rewind_to=i))
        return
    problem = _file_problem(exam.session / expected, FILE_KINDS[event["event"]], event)
    exam.files_checked += 1
    if event["event"] == "evaluated":
        # A kept episode feeds nothing either: evaluating the round again writes it again.
        files = [(expected, problem, "its")] + ([] if problem else _kept_episode_problems(exam, event))
        finished = tuple(j for j, e in enumerate(exam.lines) if e is not None and e["event"] == "finished")
        for file, problem, whose in files:
            if problem is None:
                continue
            move = f"move it to {QUARANTINE}/ and " if problem != MISSING else ""
            _add(exam, file, f"{file}: {problem}",
                 f"{move}drop {whose} journal line {i + 1}{' and the finished mark' if finished else ''}: "
                 f"`aia resume` evaluates round {event['round']} again",
                 Fix(drop_lines=(i, *finished), quarantine=(file,)))
    elif problem is not None:
        _add(exam, expected, f"{expected}: {problem}",
             _rewind_advice(exam, i, _work_name(event), move=problem != MISSING), Fix(rewind_to=i))


# What each journal event's file holds, which says how to check it.
FILE_KINDS = {"demo_saved": "episode", "episode_saved": "episode", "trained": "checkpoint", "evaluated": "record"}


def _file_problem(file: Path, kind: str, event: dict) -> str | None:
    """What is wrong with ``file``, holding a ``kind`` of FILE_KINDS (None: it loads and matches
    the seed, length or success rate that ``event`` gives of it)."""
    try:
        mode = os.lstat(file).st_mode
    except FileNotFoundError:
        return MISSING
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    if not stat.S_ISREG(mode):
        return f"is {kind_of(mode)}, not a regular file"
    try:
        if kind == "episode":
            episode = load_episode(file)
            for name, value in (("seed", episode.seed), ("length", episode.length)):
                if name in event and event[name] != value:
                    return f"does not match its journal event ({name} {value}, the journal says {event[name]})"
        elif kind == "checkpoint":
            from aia_engine.policy.checkpoint import load_checkpoint  # torch: only when there is one

            load_checkpoint(file)
        else:
            record = json.loads(read_regular(file))
            if not isinstance(record, dict) or record.get("success_rate") != event.get("success_rate"):
                return "is not the evaluation record its journal event describes"
    except AiaError as exc:
        return str(exc).removeprefix(f"{file}: ")
    except (OSError, ValueError, RecursionError) as exc:
        return f"cannot be read ({type(exc).__name__}: {exc})"
    return None


def _kept_episode_problems(exam: Examination, event: dict) -> list[tuple[str, str | None, str]]:
    """The evaluation episodes an ``evaluated`` event says its round kept for review: each must be
    a regular file that loads as an episode of that round (the review plays them)."""
    count = event.get("kept_episodes")
    out = []
    for index in range(min(count, MAX_KEPT_EVAL_EPISODES) if isinstance(count, int) else 0):
        file = kept_eval_file(event["round"], index)
        problem = _file_problem(exam.session / file, "episode", {})
        exam.files_checked += 1
        out.append((file, problem, "its evaluation's"))
    return out


def _work_name(event: dict) -> str:
    kind = event["event"]
    if kind == "demo_saved":
        return f"demonstration {event['index']}"
    if kind == "episode_saved":
        return f"round {event['round']} episode {event['index']}"
    if kind == "trained":
        return f"the round {event['round']} checkpoint"
    return f"the round {event['round']} evaluation"


def _rewind_advice(exam: Examination, i: int, what: str, move: bool = False) -> str:
    later = len(exam.lines) - i - 1
    after = f" and the {later} later event(s) built on it (their files go to {QUARANTINE}/)" if later else ""
    first = f"move it to {QUARANTINE}/ and cut" if move else "cut"
    return f"{first} the journal back to before line {i + 1}; `aia resume` then redoes {what}{after}"


# -- files with no event ------------------------------------------------------------------------


def _check_orphans(exam: Examination) -> None:
    """Files in the work folders that no event names, and unfinished writes beside the journal."""
    named = _work_files(exam.lines)
    trained = {e["round"] for e in exam.lines if e is not None and e["event"] == "trained"}
    evaluated = {e["round"] for e in exam.lines if e is not None and e["event"] == "evaluated"}
    if 0 not in trained:
        named.add(training_state_file(0))  # a stopped pre-training's state, which `aia resume` takes up
    named.update(partial_eval_file(r) for r in trained - evaluated)  # a stopped evaluation's outcomes so far
    candidates = [(f.name, f) for f in sorted(exam.session.iterdir()) if TMP_MARK in f.name]
    for directory in WORK_DIRS:
        folder = exam.session / directory
        if folder.is_dir() and not folder.is_symlink():
            candidates += [(f"{directory}/{f.name}", f) for f in sorted(folder.iterdir())]
    for rel, file in candidates:
        if rel in named or (file.is_dir() and not file.is_symlink()):
            continue
        if TMP_MARK in file.name:
            problem = f"{rel}: an unfinished write (a crash while saving)"
        else:
            problem = f"{rel}: on disk but not in the journal (saved just before a crash, or left by an older run)"
        _add(exam, rel, problem, f"move it to {QUARANTINE}/ (`aia resume` writes it again if the session "
             "needs it)", Fix(quarantine=(rel,)))


# -- repair -------------------------------------------------------------------------------------


def repair(path: Path) -> tuple[Examination, list[str]]:
    """Examine the session under its lock and apply every fix; returns what was found and done.

    A session another process is writing is refused (``SessionLockedError``); a stale lock is
    taken over, and removed when the lock is released.
    """
    path = Path(path)
    lock = SessionLock(path)
    stale = lock.holder() is not None and not lock.in_use()
    with lock:
        exam = examine(path, check_lock=False)
        done = _apply(exam)
    if stale:
        done.append(f"removed the stale {LOCK_NAME}")
    return exam, done


def _apply(exam: Examination) -> list[str]:
    """Apply every fix, all or nothing: the files are moved aside first, then the journal is
    rewritten; a failure at any point undoes what was done and raises ``DoctorError``."""
    fixes = [f.fix for f in exam.findings if f.fix is not None]
    rewinds = [f.rewind_to for f in fixes if f.rewind_to is not None]
    start = min(rewinds, default=len(exam.lines))
    dropped = set(range(start, len(exam.lines))) | {i for f in fixes for i in f.drop_lines}
    kept = [i for i in range(len(exam.lines)) if i not in dropped]
    keep_files = _work_files(exam.lines[i] for i in kept)
    aside = {f for fix in fixes for f in fix.quarantine} | _work_files(exam.lines[i] for i in dropped)
    aside = sorted(f for f in aside - keep_files if os.path.lexists(exam.session / f))
    rewrite = dropped or (exam.torn_tail and any(f.cut_torn_tail for f in fixes))
    journal = exam.session / JOURNAL
    moved: list[tuple[Path, Path]] = []
    made: list[Path] = []
    try:
        if rewrite:
            lines, _ = split_lines(read_regular(journal))
        if aside:
            target = _quarantine_dir(exam.session)
            for rel in aside:
                made += make_directories_inside(exam.session, (target / rel).parent)
                _move_within(exam.session / rel, target / rel)
                moved.append((exam.session / rel, target / rel))
        if rewrite:
            write_bytes_atomic(journal, b"".join(lines[i] + b"\n" for i in kept), inside=exam.session)
    except (OSError, AiaError) as exc:
        for source, destination in reversed(moved):
            os.rename(destination, source)
        remove_empty_directories(made)
        raise DoctorError(f"{exam.session}: the repair stopped ({exc}); nothing was changed") from None
    done = []
    if rewrite and exam.torn_tail:
        done.append(f"cut the torn last line off {JOURNAL} ({len(exam.torn_tail)} bytes)")
    if dropped:
        done.append(f"dropped {JOURNAL} line(s) {_ranges(sorted(dropped))}; `aia resume` redoes that work")
    done += [f"moved {source.relative_to(exam.session)} to {destination.relative_to(exam.session)}"
             for source, destination in moved]
    return done


def _move_within(source: Path, destination: Path) -> None:
    """Rename ``source`` to ``destination`` on the same file system (a mount point in between
    would make it a copy: refused before anything moves)."""
    if os.lstat(source).st_dev != os.lstat(destination.parent).st_dev:
        raise DoctorError(f"{destination.parent} is on another file system than {source}")
    if os.path.lexists(destination):
        raise DoctorError(f"{destination} exists already")
    os.rename(source, destination)


def _work_files(events) -> set[str]:
    """The files of the events that have one (None stands for an unreadable line)."""
    return {work_file(e) for e in events if e is not None and e["event"] in LOCATORS}


def _quarantine_dir(session: Path) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    target, n = session / QUARANTINE / stamp, 1
    while target.exists():
        n += 1
        target = session / QUARANTINE / f"{stamp}-{n}"
    return target


def _ranges(numbers: list[int]) -> str:
    """0-based line indices as 1-based ranges: [3, 4, 5, 9] -> '4-6, 10'."""
    spans: list[list[int]] = []
    for n in numbers:
        if spans and n == spans[-1][1] + 1:
            spans[-1][1] = n
        else:
            spans.append([n, n])
    return ", ".join(f"{a + 1}" if a == b else f"{a + 1}-{b + 1}" for a, b in spans)
