"""The export dialog: a session's summary as Markdown, HTML (charts inline), JSON or CSV."""

from __future__ import annotations

from pathlib import Path

from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Select, Static

from aia_engine.errors import AiaError
from aia_tui.components.fields import OrderedInput
from aia_tui.components.fills_terminal import FillsTerminal
from aia_tui.messages import ExportFailed, ExportFinished
from aia_tui.safe_text import markup_safe, one_line

FORMATS = (("Markdown", "md"), ("HTML with charts", "html"), ("JSON", "json"), ("CSV, one row per round", "csv"))


class ExportScreen(FillsTerminal, ModalScreen[None]):
    BINDINGS = [Binding("escape", "dismiss", "Close"), Binding("ctrl+e", "export", "Export")]

    def __init__(self, session: Path) -> None:
        super().__init__()
        self.session = Path(session)

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog", classes="dialog") as box:
            box.border_title = "Export"
            yield Static(f"[b]Export[/b] {markup_safe(one_line(self.session.name))}", classes="dialog-title")
            yield Label("Format")
            yield Select(FORMATS, value="md", allow_blank=False, id="export-format", compact=True)
            yield Label("Write to (empty: the session's export/ folder)")
            yield OrderedInput(placeholder=str(self.session / "export" / "summary.md"), id="export-path", compact=True)
            yield Static("", id="export-result")
            with Horizontal(classes="dialog-buttons"):
                yield Button("Export (ctrl+e)", variant="primary", id="export")
                yield Button("Close (esc)", id="close")

    @on(Select.Changed, "#export-format")
    def _format_changed(self, event: Select.Changed) -> None:
        self.query_one("#export-path", Input).placeholder = str(self.session / "export" / f"summary.{event.value}")

    @on(Button.Pressed, "#export")
    def _export_pressed(self) -> None:
        self.action_export()

    def action_export(self) -> None:
        fmt = self.query_one("#export-format", Select).value
        out = self.query_one("#export-path", Input).value.strip()
        self.query_one("#export-result", Static).update("exporting…")
        self.export(fmt, Path(out).expanduser() if out else None)

    @on(Button.Pressed, "#close")
    def _close_pressed(self) -> None:
        self.dismiss()

    @work(thread=True, exclusive=True)
    def export(self, fmt: str, out: Path | None) -> None:
        from aia_engine.data.export import export_session  # reads files only; imported when used

        try:
            self.post_message(ExportFinished(export_session(self.session, fmt, out)))
        except (AiaError, OSError) as exc:
            self.post_message(ExportFailed(str(exc)))

    def on_export_finished(self, message: ExportFinished) -> None:
        self.query_one("#export-result", Static).update(f"[b]written:[/b] {markup_safe(one_line(message.path))}")
        self.notify(f"exported to {one_line(message.path)}", markup=False)

    def on_export_failed(self, message: ExportFailed) -> None:
        self.query_one("#export-result", Static).update(f"[b]export failed:[/b] {markup_safe(message.text)}")
