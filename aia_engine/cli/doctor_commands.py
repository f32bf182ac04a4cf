"""`aia doctor SESSION [--repair]`: check a session on disk; repair it only when asked (the
parser: aia_engine.cli.doctor)."""

from __future__ import annotations

import argparse
from pathlib import Path

from aia_engine.cli.common import console, literal
from aia_engine.data.doctor import examine, repair


def cmd_doctor(args: argparse.Namespace) -> int:
    path = Path(args.session)
    exam = examine(path)
    if exam.healthy:
        console.print(f"{literal(path)}: healthy ({len(exam.lines)} journal events, "
                      f"{exam.files_checked} files checked)", highlight=False, soft_wrap=True)
        return 0
    for finding in exam.findings:
        console.print(f"[bold red]problem:[/] {literal(finding.problem)}", highlight=False, soft_wrap=True)
        label = "repair" if finding.repairable else "cannot repair"
        console.print(f"  [bold]{label}:[/] {literal(finding.advice)}", highlight=False, soft_wrap=True)
    repairable = sum(f.repairable for f in exam.findings)
    if not args.repair:
        hint = f"; run `aia doctor {path} --repair` to repair them" if repairable else ""
        console.print(f"{len(exam.findings)} problem(s), {repairable} repairable{literal(hint)} "
                      "(nothing was changed)", highlight=False, soft_wrap=True)
        return 1
    if repairable:
        _, done = repair(path)
        for action in done:
            console.print(f"[bold green]repaired:[/] {literal(action)}", highlight=False, soft_wrap=True)
    after = examine(path)
    if after.healthy:
        console.print(f"{literal(path)}: healthy now; `aia resume {literal(path)}` redoes any dropped work",
                      highlight=False, soft_wrap=True)
        return 0
    console.print(f"{len(after.findings)} problem(s) remain; see above for what to do", highlight=False, soft_wrap=True)
    return 1
