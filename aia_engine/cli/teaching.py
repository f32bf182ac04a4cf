"""The headless teaching commands' parsers: `aia methods`, `run`, `resume`, `sessions` and
`export` (run by aia_engine.cli.session_commands, which only reads, and
aia_engine.cli.teaching_commands, which runs sessions)."""

from __future__ import annotations

import argparse

from aia_engine.cli.common import (
    Command, add_spec_options, existing_dir, output_dir, output_file_or_dir, teacher_name,
)
from aia_engine.data.dataset_export import DATASET_FORMATS
from aia_engine.data.export import FORMATS


SESSION_WINS = "--session wins over --sessions-dir, which is then not used"


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add `methods`, `run`, `resume`, `sessions` and `export`."""
    meth = sub.add_parser("methods", help="list the methods and what each sets")
    meth.set_defaults(func=Command("aia_engine.cli.session_commands:cmd_methods"))

    run = sub.add_parser("run", help="run a teaching session headless with a simulated teacher")
    add_spec_options(run, required=("task", "method"),
                     overrides={"teacher": {"type": teacher_name, "help": "simulated teacher profile (default %(default)s)"}})
    run.add_argument("--session", type=output_dir, help=f"session directory, used as given: {SESSION_WINS} "
                     "(default: a new one under the sessions directory)")
    run.add_argument("--sessions-dir", type=output_dir,
                     help="where the new session is made when --session is not given (default: see `aia sessions`)")
    run.set_defaults(func=Command("aia_engine.cli.teaching_commands:cmd_run"))

    resume = sub.add_parser("resume", help="continue a stopped session")
    resume.add_argument("session", type=existing_dir, help="session directory")
    resume.set_defaults(func=Command("aia_engine.cli.teaching_commands:cmd_resume"))

    sess = sub.add_parser("sessions", help="list sessions")
    sess.add_argument("--sessions-dir", type=existing_dir, help="where sessions live (default: $AIA_SESSIONS_DIR, a checkout's sessions/, or the user data directory)")
    sess.set_defaults(func=Command("aia_engine.cli.session_commands:cmd_sessions"))

    exp = sub.add_parser(
        "export", help="write a session's summary (Markdown, HTML, JSON, CSV) or its episodes as "
        "training data (LeRobot, robomimic)",
    )
    exp.add_argument("session", type=existing_dir, help="session directory")
    exp.add_argument("destination", nargs="?", metavar="DEST", type=output_file_or_dir, help="where to write, as --out")
    exp.add_argument("--format", default="md", choices=(*FORMATS, *DATASET_FORMATS),
                     help="md | html | json | csv: the summary (default md); lerobot: a LeRobot dataset "
                     "directory; robomimic: a robomimic HDF5 file")
    exp.add_argument("--out", type=output_file_or_dir, help="file, or an existing directory (default SESSION/export/summary.FORMAT, "
                     "SESSION/export/lerobot, SESSION/export/robomimic.hdf5); for lerobot, the dataset directory")
    exp.add_argument("--force", action="store_true",
                     help="lerobot, robomimic: replace an existing file or an earlier export's directory")
    exp.set_defaults(func=Command("aia_engine.cli.session_commands:cmd_export"), parser=exp)
    _parse_intermixed(exp)


def _parse_intermixed(parser: argparse.ArgumentParser) -> None:
    """Let positionals follow options: `aia export SESSION --format lerobot DIR` reads DIR as
    DEST. On its own argparse binds an optional positional in the first run of positionals
    (SESSION), leaving DIR unrecognised; intermixed parsing collects them all first."""
    plain = parser.parse_known_args
    inside = False

    def parse_known_args(args=None, namespace=None):
        nonlocal inside
        if inside:  # parse_known_intermixed_args parses twice through this method
            return plain(args, namespace)
        inside = True
        try:
            return parser.parse_known_intermixed_args(args, namespace)
        finally:
            inside = False

    parser.parse_known_args = parse_known_args
