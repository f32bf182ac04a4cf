"""The terminal's colours: truecolor or 256, as the operator chose them or as the environment
says ("auto").

Terminals announce 24-bit colour in COLORTERM, which ssh does not forward (only TERM), so a
truecolor terminal reached over ssh looks like a 256-colour one: the scene's table turns olive.
"auto" then guesses 256, and the start screen says so and how to get truecolor.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from aia_engine.errors import AiaError

CHOICES = ("auto", "truecolor", "256")


class UnknownColourError(AiaError):
    def __init__(self, name: str) -> None:
        super().__init__(f"unknown colour setting {name!r}; valid: {', '.join(CHOICES)}")


@dataclass(frozen=True)
class Colours:
    choice: str  # what the operator asked for: one of CHOICES
    system: str  # what the app draws with: "truecolor" or "256"
    guessed: bool  # "auto" found no sign of truecolor and chose 256
    over_ssh: bool


def resolve(choice: str, environ: Mapping[str, str]) -> Colours:
    if choice not in CHOICES:
        raise UnknownColourError(choice)
    over_ssh = bool(environ.get("SSH_CONNECTION") or environ.get("SSH_TTY"))
    if choice != "auto":
        return Colours(choice, choice, False, over_ssh)
    truecolor = environ.get("COLORTERM", "").lower() in ("truecolor", "24bit") or \
        environ.get("TERM", "").endswith("-direct")
    return Colours(choice, "truecolor" if truecolor else "256", not truecolor, over_ssh)


def hint(colours: Colours) -> str:
    """What the start screen says about the colours: nothing unless 256 was a guess."""
    if not colours.guessed:
        return ""
    why = "ssh does not forward COLORTERM" if colours.over_ssh else "COLORTERM is not set"
    return (f"256 colours guessed: {why}. For truecolor pick it above, run with --color truecolor, "
            "or add SendEnv COLORTERM to ~/.ssh/config (AcceptEnv COLORTERM on the server).")
