"""What a new session can be made of: tasks (with their stages), methods, teacher profiles and
the session settings with their ranges, as the engine serves them.

The engine's registries import the simulator, which this process never loads: the engine
process prints its catalog (``python -m aia_engine.server --catalog``, about half a second, in a
worker) as one protocol message, which is decoded and checked as any message from it is.
"""

from __future__ import annotations

import subprocess

from aia_engine.errors import AiaError
from aia_engine.protocol import PROTOCOL_VERSION, Catalog, ProtocolError, decode_json, decode_message
from aia_tui.client import ENGINE


class CatalogError(AiaError):
    pass


def load_catalog(timeout: float = 60.0, engine: list[str] = ENGINE) -> Catalog:
    try:
        done = subprocess.run([*engine, "--catalog"], capture_output=True, text=True, timeout=timeout,
                              check=False, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CatalogError(f"could not list tasks and methods: {exc}") from None
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        tail = done.stderr.strip().splitlines()[-1:] or ["no output"]
        raise CatalogError(f"could not list tasks and methods: {tail[0]}")
    return parse_catalog(lines[-1])  # the simulator prints a banner before it


def parse_catalog(line: str) -> Catalog:
    """The engine's catalog line as a Catalog; CatalogError names what is wrong with it."""
    try:
        catalog = decode_message(decode_json(line.encode()))
    except ProtocolError as exc:
        raise CatalogError(f"could not list tasks and methods: the engine's catalog is malformed ({exc})") from None
    if not isinstance(catalog, Catalog):
        raise CatalogError(f"could not list tasks and methods: the engine answered {catalog.type!r}, not a catalog")
    if catalog.protocol != PROTOCOL_VERSION:
        raise CatalogError(f"the engine speaks protocol {catalog.protocol}, this app {PROTOCOL_VERSION}: "
                           "the app and the engine come from different installs; reinstall aia-studio")
    return catalog
