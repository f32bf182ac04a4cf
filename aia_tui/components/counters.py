"""The feedback counters behind the correction weight: N_pos, N_neg, N_cor, F_cor and alpha."""

from __future__ import annotations

from textual.widgets import Static


def _number(value, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


class CountersPanel(Static):
    """Cumulative step counts over the session's teaching episodes (this episode's in brackets)."""

    _shown = ""

    def show(self, counts: dict, episode_counts: dict | None, alpha: float | None, interventions: int | None) -> None:
        here = episode_counts or {}

        def row(label: str, key: str) -> str:
            total = counts.get(key)
            extra = f" (+{here[key]})" if key in here else ""
            return f"{label} {'–' if total is None else total}{extra}"

        self.show_text("\n".join([
            row("N_pos", "n_pos"),
            row("N_neg", "n_neg"),
            row("N_cor", "n_cor"),
            f"F_cor {_number(counts.get('f_cor'))}  α {_number(alpha)}",
            f"take-overs {'–' if interventions is None else interventions}",
        ]))

    def show_text(self, text: str) -> None:
        """Repaint only on a change, without a layout pass (the panel's size is fixed)."""
        if text != self._shown:
            self._shown = text
            self.update(text, layout=False)
