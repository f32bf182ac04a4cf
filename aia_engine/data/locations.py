"""Where sessions and cached work live by default.

Sessions, in order: ``--sessions-dir`` (passed in), the ``AIA_SESSIONS_DIR`` environment variable, the
``sessions/`` directory of a checkout when run from inside one (a directory with this project's
``pyproject.toml`` and a ``sessions/`` folder), else the platform's user data directory
(e.g. ``~/.local/share/aia-studio/sessions`` on Linux). Cached work (round 0, evaluations,
the simulator's light robot model): ``AIA_CACHE_DIR``, else the platform's user cache directory.
"""

from __future__ import annotations

import os
from pathlib import Path

import platformdirs

ENV_VAR = "AIA_SESSIONS_DIR"
CACHE_ENV_VAR = "AIA_CACHE_DIR"


def checkout_sessions_dir(start: Path) -> Path | None:
    for directory in (start, *start.parents):
        project = directory / "pyproject.toml"
        if project.is_file() and (directory / "sessions").is_dir():
            try:
                if 'name = "aia-studio"' in project.read_text():
                    return directory / "sessions"
            except OSError:
                return None
    return None


def sessions_dir(override: str | None = None) -> Path:
    if override:
        return Path(override)
    if os.environ.get(ENV_VAR):
        return Path(os.environ[ENV_VAR])
    return checkout_sessions_dir(Path.cwd()) or Path(platformdirs.user_data_dir("aia-studio")) / "sessions"


def cache_dir() -> Path:
    return Path(os.environ.get(CACHE_ENV_VAR) or platformdirs.user_cache_dir("aia-studio"))
