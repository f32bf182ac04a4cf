"""A fork server for the fault-injection tests: `aia` commands without the import cost.

It imports the engine once (torch, pybullet: seconds on a small machine), then for each
request line ``{"argv": [...], "log": PATH}`` on stdin forks a child that runs
``aia_engine.cli.main(argv)`` with its stdout and stderr going to PATH, answers
``{"pid": N}`` at once and ``{"pid": N, "exit": STATUS}`` when the child has ended (a negative
status is the signal that killed it). The child is the same code `aia` runs, started warm, so a
test can kill it at many moments in the time one cold start would take.
"""

from __future__ import annotations

import json
import os
import sys
import traceback

import aia_engine.cli.teaching_commands  # noqa: F401  (the commands it runs: `aia run`, `aia resume`)
import aia_engine.teach.loop  # noqa: F401  (torch, pybullet)
import torch._dynamo  # noqa: F401  (the first optimiser imports it: seconds, in every child otherwise)
from aia_engine.cli import main


def reply(message: dict) -> None:
    sys.stdout.write(json.dumps(message) + "\n")
    sys.stdout.flush()


def child(argv: list[str], log: str) -> None:
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # never back into the server's loop


def serve() -> None:
    for line in sys.stdin:
        request = json.loads(line)
        pid = os.fork()
        if pid == 0:
            child(request["argv"], request["log"])
        reply({"pid": pid})
        _, status = os.waitpid(pid, 0)
        reply({"pid": pid, "exit": os.waitstatus_to_exitcode(status)})


if __name__ == "__main__":
    reply({"ready": True})
    serve()
