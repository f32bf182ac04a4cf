"""The app's own Textual messages: what workers (threads) report back to the event loop."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from textual.message import Message

from aia_tui.catalog import Catalog
from aia_tui.graphics import Picture
from aia_tui.sessions import Playback, SessionDetail, SessionSummary


@dataclass
class PictureReady(Message):
    """A camera frame encoded off the event loop, ready to paint."""

    picture: Picture
    key: object


@dataclass
class CatalogLoaded(Message):
    catalog: Catalog


@dataclass
class CatalogFailed(Message):
    text: str


@dataclass
class EngineStarted(Message):
    """The engine process is up and connected; ``client`` talks to it."""

    client: object
    options: dict


@dataclass
class EngineStartFailed(Message):
    text: str


@dataclass
class SessionsListed(Message):
    sessions: list[SessionSummary]


@dataclass
class SessionRead(Message):
    detail: SessionDetail
    timelines: dict[tuple[int, int], list[str] | str]  # (round, index) -> controls, or the problem


@dataclass
class LastFrames(Message):
    """A resumed session's newest saved frames, shown until the engine sends live ones."""

    wrist: object  # np.ndarray (H, W, 3) uint8
    scene: object | None
    label: str


@dataclass
class SessionReadFailed(Message):
    path: Path
    text: str


@dataclass
class PlaybackLoaded(Message):
    label: str
    playback: Playback


@dataclass
class PlaybackFailed(Message):
    text: str


@dataclass
class ExportFinished(Message):
    path: Path


@dataclass
class ExportFailed(Message):
    text: str
