"""The engine process's command line (``python -m aia_engine.server``): light until a session
starts, so its help and its catalog load no more than they need."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from aia_engine.cli.common import add_spec_options, existing_dir, output_dir, spec_from_args
from aia_engine.data.session import KEYBOARD_TEACHER as KEYBOARD
from aia_engine.engine.transport import ACCEPT_TIMEOUT_S, listen, log_line
from aia_engine.errors import AiaError
from aia_engine.protocol import speed_problem


def speed_factor(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    problem = speed_problem(value)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m aia_engine.server", description="run one teaching session for one app"
    )
    parser.add_argument("--socket", help="Unix socket path, in a 0700 directory")
    parser.add_argument("--catalog", action="store_true",
                        help="print the catalog (tasks, methods, teacher profiles, session settings) "
                             "as one JSON line and exit")
    parser.add_argument("--resume", metavar="SESSION", type=existing_dir, help="continue this session directory")
    add_spec_options(parser, overrides={"teacher": {"default": KEYBOARD}})
    parser.add_argument("--session", type=output_dir,
                        help="session directory, used as given: it wins over --sessions-dir "
                             "(default: a new one under the sessions directory)")
    parser.add_argument("--sessions-dir", type=output_dir, help="where the new session is made without --session")
    parser.add_argument("--pace", action="store_true",
                        help="pace a scripted teacher at the control rate (the keyboard always is)")
    parser.add_argument("--speed", type=speed_factor, default=1.0,
                        help="slow-motion factor (1 = real time)")
    parser.add_argument("--no-scene-camera", action="store_true",
                        help="do not render the scene view during teaching episodes")
    parser.add_argument("--accept-timeout", type=float, default=ACCEPT_TIMEOUT_S,
                        help="seconds to wait for the app to connect")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.catalog:
        from aia_engine.engine.catalog import catalog  # the registries load the simulator: only for --catalog

        # One line on stdout, last: the simulator may print a banner before it.
        print(json.dumps(catalog().to_dict(), separators=(",", ":")), flush=True)
        return 0
    if not args.socket:
        parser.error("the engine needs --socket PATH (or --catalog)")
    if args.resume:
        given = [f"--{name}" for name in ("task", "method") if getattr(args, name)]
        if given:
            parser.error(f"--resume continues a session as it was created; drop {', '.join(given)}")
    elif not (args.task and args.method):
        parser.error("a new session needs --task and --method (or --resume SESSION)")
    socket_path = Path(args.socket)
    try:
        server = listen(socket_path)
    except AiaError as exc:
        log_line(f"error: {exc}")
        return 1
    try:
        # The session's modules (torch, pybullet) load while the app connects.
        from aia_engine.engine.driver import NewSession, serve

        new = NewSession(spec_from_args(args), session=args.session, sessions_dir=args.sessions_dir) \
            if not args.resume else None
        return serve(server, new=new, resume=args.resume, pace=args.pace, speed=args.speed,
                     scene_camera=not args.no_scene_camera, accept_timeout=args.accept_timeout)
    except AiaError as exc:
        log_line(f"error: {exc}")
        return 1
    finally:
        server.close()
        socket_path.unlink(missing_ok=True)
