"""The parser of `aia doctor SESSION [--repair]` (run by aia_engine.cli.doctor_commands).

Exit status: 0 healthy (or healthy after --repair), 1 problems remain, 2 bad usage.
"""

from __future__ import annotations

import argparse

from aia_engine.cli.common import Command, existing_dir


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add `doctor`."""
    doc = sub.add_parser("doctor", help="check a session on disk for damage; repair it with --repair")
    doc.add_argument("session", type=existing_dir, help="session directory")
    doc.add_argument("--repair", action="store_true",
                     help="apply the repairs listed (files are moved to SESSION/quarantine/, never deleted)")
    doc.set_defaults(func=Command("aia_engine.cli.doctor_commands:cmd_doctor"))
