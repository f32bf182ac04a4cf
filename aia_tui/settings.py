"""The app's remembered settings (a small JSON file in the platform's config directory) and
its themes (TOML files read at start and registered as Textual themes)."""

from __future__ import annotations

import json
import os
import sys
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import platformdirs
from textual.theme import Theme

from aia_engine.errors import AiaError
from aia_tui.colour import CHOICES as COLOUR_CHOICES

APP_NAME = "aia-studio"
SETTINGS_FILE = "tui.json"
DEFAULT_THEME = "dark"
CHECKOUT_THEMES = Path(__file__).resolve().parents[1] / "themes"
# Where a (non-editable) install puts the same files: pyproject's data-files.
INSTALLED_THEMES = Path(sys.prefix) / "share" / APP_NAME / "themes"
_THEME_FIELDS = {f.name for f in fields(Theme)}


def config_dir() -> Path:
    return Path(platformdirs.user_config_dir(APP_NAME))


class UnknownThemeError(AiaError):
    def __init__(self, name: str, valid: list[str]) -> None:
        super().__init__(f"unknown theme {name!r}; valid themes: {', '.join(valid)}")


@dataclass
class Settings:
    theme: str | None = None
    color: str | None = None  # auto | truecolor | 256 (aia_tui.colour)

    @classmethod
    def load(cls, path: Path) -> "Settings":
        """The saved settings; a missing or damaged file, or a damaged value, gives the defaults
        (it is rewritten on the next save)."""
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError):
            return cls()
        if not isinstance(data, dict):
            return cls()
        theme, color = data.get("theme"), data.get("color")
        return cls(theme=theme if isinstance(theme, str) else None,
                   color=color if color in COLOUR_CHOICES else None)

    def save(self, path: Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
        tmp.write_text(json.dumps({"theme": self.theme, "color": self.color}, indent=2) + "\n")
        os.replace(tmp, path)


def read_theme(path: Path) -> Theme:
    """One theme file; the theme's name defaults to the file's stem."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise AiaError(f"{path}: not a readable TOML theme ({exc})") from None
    unknown = set(data) - _THEME_FIELDS
    if unknown:
        raise AiaError(f"{path}: unknown theme fields {', '.join(sorted(unknown))}")
    data.setdefault("name", Path(path).stem)
    if "primary" not in data:
        raise AiaError(f"{path}: a theme needs at least 'primary'")
    try:
        return Theme(**data)
    except TypeError as exc:
        raise AiaError(f"{path}: {exc}") from None


def read_themes(directories: list[Path]) -> tuple[list[Theme], list[str]]:
    """Every ``*.toml`` theme in ``directories`` (later ones override earlier ones by name),
    and a message for each file that could not be read."""
    themes: dict[str, Theme] = {}
    problems = []
    for directory in directories:
        for path in sorted(Path(directory).glob("*.toml")):
            try:
                theme = read_theme(path)
            except AiaError as exc:
                problems.append(str(exc))
                continue
            themes[theme.name] = theme
    return list(themes.values()), problems
