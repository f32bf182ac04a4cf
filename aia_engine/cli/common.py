"""What every command shares: the consoles, CliError, the lazy command reference, argument types
and small helpers."""

from __future__ import annotations

import argparse
import errno
import importlib
import json
import os
import stat
import sys
from collections.abc import Callable
from dataclasses import MISSING, dataclass
from pathlib import Path

from rich.console import Console
from rich.markup import escape

from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.session import (
    KEYBOARD_TEACHER, SessionSpec, registry_names, setting_problem, spec_field, spec_fields,
)
from aia_engine.errors import AiaError
from aia_engine.protocol import SettingInfo
from aia_engine.text import visible

# Piped output (files, logs, tests) gets room for the tables instead of Rich's 80 columns.
console = Console(width=None if sys.stdout.isatty() else 132)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 132)


class CliError(AiaError):
    """A problem the user can fix; the message says what and how. Exit status 1."""


@dataclass(frozen=True)
class Command:
    """A command's implementation named ``"package.module:function"``, imported only when the
    command runs (``set_defaults(func=Command(...))``). The parsers name every command this way,
    so building them, `aia --help` included, imports no implementation module; each of those
    imports what it needs (torch, the simulator) at its top."""

    target: str

    def resolve(self) -> Callable[[argparse.Namespace], int]:
        module, _, name = self.target.partition(":")
        return getattr(importlib.import_module(module), name)

    def __call__(self, args: argparse.Namespace) -> int:
        return self.resolve()(args)


def literal(text: object) -> str:
    """Untrusted text (names, notes, labels, paths, messages) as Rich markup that prints it as it
    is: control characters shown as escapes (\\x1b), square brackets never read as tags."""
    return escape(visible(text))


# -- argument types ------------------------------------------------------------------------


def count(upper: int, lowest: int = 1) -> Callable[[str], int]:
    """An argparse type: a whole number from ``lowest`` to ``upper`` (a bound from
    ``aia_engine.limits``), so a typo cannot start a run that exhausts the machine."""

    def parse(text: str) -> int:
        value = _int(text)
        if not lowest <= value <= upper:
            raise argparse.ArgumentTypeError(
                f"must be a whole number from {lowest} to {upper}, got {_shown(text)}"
            )
        return value

    return parse


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {_shown(text)}") from None


def _shown(text: str, limit: int = 60) -> str:
    """Text as an error message quotes it: control characters escaped, cut short if long."""
    shown = visible(repr(text))
    return shown if len(shown) <= limit else f"{shown[:limit]}… ({len(text)} characters)"


# -- session settings, from the one schema (aia_engine.data.session.SessionSpec) --------------


def spec_type(setting: str) -> Callable[[str], object]:
    """The argparse type of the SessionSpec field ``setting``: the text read as the field's type
    and checked by the same function that checks a session.json."""
    whole = "range" in spec_field(setting).metadata

    def parse(text: str) -> object:
        value: object = text
        if whole:
            try:
                value = int(text)
            except ValueError:
                pass  # the check below says what a valid value is
        problem = setting_problem(setting, value)
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return value

    parse.__name__ = setting
    return parse


def spec_option(setting: str) -> str:
    """The command-line option of a SessionSpec field (``--demos`` for initial_demos)."""
    return "--" + (spec_field(setting).metadata.get("option") or setting).replace("_", "-")


def add_spec_options(
    parser: argparse.ArgumentParser,
    *,
    required: tuple[str, ...] = (),
    defaults: bool = True,
    overrides: dict[str, dict] | None = None,
) -> None:
    """One option for each SessionSpec setting, with the schema's type, range, default and help.

    ``required`` names the settings that must be given; ``defaults=False`` leaves the ones not
    given None (for a caller that fills them in itself); ``overrides`` gives a setting's other
    add_argument keywords where a command narrows it (`aia run` takes only simulated teachers).
    """
    for f in spec_fields():
        meta = f.metadata
        if not meta.get("cli", True):
            continue
        has_default = defaults and f.default is not MISSING and f.name not in required
        keywords: dict = {"type": spec_type(f.name), "help": meta["help"]}
        if meta.get("option"):
            keywords["help"] += f" (the session's {f.name})"
        if "range" in meta:
            keywords["help"] += " ({}-{}{})".format(*meta["range"], ", default %(default)s" if has_default else "")
        elif has_default:
            keywords["help"] += " (default %(default)s)"
        if f.name in required:
            keywords["required"] = True
        elif has_default:
            keywords["default"] = f.default
        keywords.update((overrides or {}).get(f.name, {}))
        parser.add_argument(spec_option(f.name), **keywords)


def spec_dest(setting: str) -> str:
    """The attribute of parsed arguments that holds a SessionSpec field (``demos`` for initial_demos)."""
    return spec_option(setting)[2:].replace("-", "_")


def spec_from_args(args: argparse.Namespace, **given) -> SessionSpec:
    """The SessionSpec of the options ``add_spec_options`` added (``given`` wins; a setting left
    None takes the schema's default)."""
    values = {f.name: getattr(args, spec_dest(f.name), None) for f in spec_fields() if f.metadata.get("cli", True)}
    values.update(given)
    return SessionSpec(**{name: value for name, value in values.items() if value is not None})


def spec_settings() -> tuple[SettingInfo, ...]:
    """SessionSpec's whole-number settings, as the catalog describes them to a form (the
    start screen's fields): label, option, default, range and help."""
    return tuple(
        SettingInfo(name=f.name, label=f.metadata["label"], option=spec_option(f.name), default=f.default,
                    low=f.metadata["range"][0], high=f.metadata["range"][1], help=f.metadata["help"],
                    start_default=f.metadata.get("start"))
        for f in spec_fields() if "range" in f.metadata
    )


def seed_int(text: str) -> int:
    return spec_type("seed")(text)


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 0 and below 1, got {text!r}")
    return value


def method_name(text: str) -> str:
    return spec_type("method")(text)


def teacher_name(text: str) -> str:
    """A simulated teacher profile: a teacher of the schema other than the keyboard, which only
    the app can drive."""
    profiles = [name for name in registry_names("teacher") if name != KEYBOARD_TEACHER]
    if text not in profiles:
        app = f" ({KEYBOARD_TEACHER} is the operator, in the app: `aia teach`)" if text == KEYBOARD_TEACHER else ""
        raise argparse.ArgumentTypeError(
            f"unknown teacher profile {_shown(text)}; valid profiles: {', '.join(profiles)}{app}")
    return text


def task_name(text: str) -> str:
    return spec_type("task")(text)


# -- path types: every path argument is checked before a command starts ------------------------

class PathProblem(argparse.ArgumentTypeError):
    """A path argument that names something that cannot be used: a problem with files, so `aia`
    exits 1 (see Parser), not 2 as for other bad arguments."""


class Parser(argparse.ArgumentParser):
    """argparse's parser, except that a path argument's problem is a CliError (exit status 1)."""

    def error(self, message: str):
        failure = sys.exc_info()[1]  # error() is called while handling the ArgumentError
        if isinstance(failure, argparse.ArgumentError) and isinstance(failure.__context__, PathProblem):
            raise CliError(message)
        super().error(message)


NAME_MAX = 255  # bytes in one file name (ext4, xfs, btrfs, tmpfs, APFS)
PATH_MAX = 4095  # bytes in a whole path


def output_dir(text: str) -> str:
    """A directory to write into: an existing one, or one that can be made (no part of it a file)."""
    path = _checked_path(text)
    info = _stat(path)
    if info is None:
        _check_can_make(path)
    elif not _is_dir(info):
        raise PathProblem(f"{shown_path(path)} is a file, not a directory; name a directory "
                                         "(it is made if missing)")
    return text


def output_file(text: str) -> str:
    """A file to write: not a directory, in a directory that exists."""
    path = _checked_path(text)
    info = _stat(path)
    if info is not None and _is_dir(info):
        raise PathProblem(f"{shown_path(path)} is a directory; name a file to write")
    if info is not None and not _is_file(info):
        raise PathProblem(f"{shown_path(path)} is not a regular file; name a file to write")
    parent = path.parent
    parent_info = _stat(parent)
    if parent_info is None:
        raise PathProblem(f"the directory {shown_path(parent)} does not exist; create it "
                                         "or name a file in a directory that exists")
    if not _is_dir(parent_info):
        raise PathProblem(f"{shown_path(parent)} is a file, not a directory, so "
                                         f"{shown_path(path)} cannot be written")
    return text


def output_file_or_dir(text: str) -> str:
    """A file to write, or an existing directory to write a file of its own name into."""
    info = _stat(_checked_path(text))
    return text if info is not None and _is_dir(info) else output_file(text)


def existing_dir(text: str) -> str:
    path = _checked_path(text)
    info = _stat(path)
    if info is None:
        raise PathProblem(f"{shown_path(path)} is not a directory: it does not exist")
    if not _is_dir(info):
        raise PathProblem(f"{shown_path(path)} is not a directory: it is a file")
    return text


def existing_file(text: str) -> str:
    path = _checked_path(text)
    info = _stat(path)
    if info is None:
        raise PathProblem(f"{shown_path(path)} is not a file: it does not exist")
    if _is_dir(info):
        raise PathProblem(f"{shown_path(path)} is a directory, not a file")
    if not _is_file(info):
        raise PathProblem(f"{shown_path(path)} is not a regular file")
    return text


def shown_path(path: object, limit: int = 120) -> str:
    """A path as a message names it: control characters escaped, the middle of a long one left out."""
    text = visible(str(path))
    if len(text) <= limit:
        return text
    return f"{text[:limit // 2]}…{text[-limit // 4:]} ({len(str(path))} characters)"


def _checked_path(text: str) -> Path:
    if not text:
        raise PathProblem("an empty path; name a file or directory")
    if "\0" in text:
        raise PathProblem(f"{shown_path(text)} contains a NUL character")
    encoded = os.fsencode(text)
    for name in encoded.split(b"/"):
        if len(name) > NAME_MAX:
            raise PathProblem(
                f"a name in {shown_path(text)} is {len(name)} bytes long; a file name can have at most "
                f"{NAME_MAX}: choose a shorter one"
            )
    if len(encoded) > PATH_MAX:
        raise PathProblem(
            f"{shown_path(text)} is {len(encoded)} bytes long; a path can have at most {PATH_MAX}: choose a shorter one"
        )
    return Path(text)


def _stat(path: Path) -> os.stat_result | None:
    """``path``'s status (following links), None where nothing is there; any other failure
    is a message naming the path."""
    try:
        return os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno == errno.ENOTDIR:
            raise PathProblem(f"{shown_path(_file_in_the_way(path))} is a file, not a "
                                             f"directory, so {shown_path(path)} cannot be used") from None
        raise PathProblem(f"cannot use {shown_path(path)}: {exc.strerror}") from None


def _file_in_the_way(path: Path) -> Path:
    """The first of ``path``'s ancestors, from the root down, that is not a directory."""
    for ancestor in reversed(path.parents):
        try:
            if not _is_dir(os.stat(ancestor)):
                return ancestor
        except OSError:
            break
    return path.parent


def _check_can_make(path: Path) -> None:
    """A missing directory can be made when its nearest existing ancestor is a directory."""
    for ancestor in path.absolute().parents:
        info = _stat(ancestor)
        if info is not None:
            if not _is_dir(info):
                raise PathProblem(f"{shown_path(ancestor)} is a file, not a directory, so "
                                                 f"{shown_path(path)} cannot be made")
            return


def _is_dir(info: os.stat_result) -> bool:
    return stat.S_ISDIR(info.st_mode)


def _is_file(info: os.stat_result) -> bool:
    return stat.S_ISREG(info.st_mode)


def _say(text: str) -> None:
    """Print ``text`` as it is (no markup, no highlighting)."""
    console.print(text, markup=False, highlight=False)


def _write_json(path: str | None, data: dict) -> None:
    if path:
        write_bytes_atomic(Path(path), (json.dumps(data, indent=2) + "\n").encode())
        console.print(f"wrote {path}")


def _paper_results() -> dict | None:
    """The paper's figures from ../shared/reference, when this checkout sits beside it."""
    path = Path(__file__).resolve().parents[3] / "shared" / "reference" / "paper_results.json"
    return json.loads(path.read_text()) if path.exists() else None
